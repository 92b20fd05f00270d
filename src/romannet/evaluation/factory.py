"""Building an evaluation's environment and policy from configuration, in this process or a worker's."""

from __future__ import annotations

from pathlib import Path

from romannet.envs.config import EnvConfig
from romannet.envs.manipulation import ManipulationEnv
from romannet.envs.policies import Policy, make_scripted_policy
from romannet.sim.config import WorkbenchConfig
from romannet.tasks import make_task
from romannet.tasks.config import TaskConfig


def make_env(task: TaskConfig, sim: WorkbenchConfig, env: EnvConfig) -> ManipulationEnv:
    """The task's environment on a workbench of ``sim``, with the pixel action grid of ``env``."""
    return ManipulationEnv(make_task(task.name, **task.options()), sim=sim, rotations=env.rotations)


def make_policy(name: str, env: ManipulationEnv) -> Policy:
    """``random``, ``oracle``, or the greedy policy of a training run's folder."""
    if Path(name).is_dir():
        from romannet.learning.policy import GreedyPolicy

        return GreedyPolicy.from_run(Path(name), env)
    return make_scripted_policy(name, env)


def policy_label(name: str) -> str:
    """How records and tables name a policy: a run folder by its name."""
    return Path(name).name if Path(name).is_dir() else name
