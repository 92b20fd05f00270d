"""Building an evaluation's environment and policy from configuration, in this process or a worker's."""

from __future__ import annotations

from pathlib import Path

from romannet.envs.config import EnvConfig
from romannet.envs.manipulation import ManipulationEnv
from romannet.envs.policies import Policy, make_scripted_policy
from romannet.learning.config import ImitationConfig, LearningConfig
from romannet.sim.config import WorkbenchConfig
from romannet.tasks import make_task
from romannet.tasks.config import TaskConfig

#: ``--policy pretrained:NAME`` names a policy shipped with the package (see romannet.evaluation.pretrained).
PRETRAINED = "pretrained:"


def make_env(task: TaskConfig, sim: WorkbenchConfig, env: EnvConfig) -> ManipulationEnv:
    """The task's environment on a workbench of ``sim``, with the pixel action grid of ``env``."""
    return ManipulationEnv(make_task(task.name, **task.options()), sim=sim, rotations=env.rotations)


def make_policy(name: str, env: ManipulationEnv, learning: LearningConfig | None = None,
                imitation: ImitationConfig | None = None) -> Policy:
    """``random``, ``oracle``, ``pretrained:NAME`` (shipped with the package), or the greedy policy of a training
    run's folder (of the kind its config.json says). ``learning``: the settings a trial-and-error policy evaluates
    with (the run's own with the command line's overrides, e.g. ``learning.learn_while_evaluating``), and
    ``imitation`` a demonstration-trained one's (e.g. ``imitation.decision``); None: the run's own."""
    if name.startswith(PRETRAINED):
        from romannet.evaluation.pretrained import load_pretrained

        return load_pretrained(name, env, learning)
    if Path(name).is_dir():
        from romannet.learning.policy import DemonstrationPolicy, GreedyPolicy, read_run_config

        if read_run_config(Path(name)).get("learner", "trial-and-error") == "demonstrations":
            return DemonstrationPolicy.from_run(Path(name), env, imitation)
        return GreedyPolicy.from_run(Path(name), env, learning)
    return make_scripted_policy(name, env)


def policy_label(name: str) -> str:
    """How records and tables name a policy: a run folder by its name, ``pretrained:NAME`` as pretrained-NAME."""
    if name.startswith(PRETRAINED):
        return name.replace(":", "-")
    return Path(name).name if Path(name).is_dir() else name
