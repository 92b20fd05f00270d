"""Building an evaluation's environment and policy from configuration, in this process or a worker's."""

from __future__ import annotations

from pathlib import Path

import torch

from romannet.config import RunConfig
from romannet.envs.config import EnvConfig
from romannet.envs.manipulation import ManipulationEnv
from romannet.envs.policies import SCRIPTED, Policy, make_scripted_policy
from romannet.errors import RomannetError
from romannet.evaluation.policies import load_run_policy
from romannet.evaluation.pretrained import PRETRAINED, load_pretrained, pretrained_dir
from romannet.sim.config import WorkbenchConfig
from romannet.tasks import make_task
from romannet.tasks.config import TaskConfig


def make_env(task: TaskConfig, sim: WorkbenchConfig, env: EnvConfig, training: bool = False) -> ManipulationEnv:
    """The task's environment on a workbench of ``sim``, with the pixel action grid of ``env``; ``training``: a
    training run's, with the task's training-only options (``TaskConfig.train_drop_region``)."""
    return ManipulationEnv(make_task(task.name, **task.options(training)), sim=sim, rotations=env.rotations,
                           pick_span=env.pick_span)


def make_policy(name: str, env: ManipulationEnv, config: RunConfig | None = None,
                device: str | torch.device = "auto", checkpoint: int | None = None) -> Policy:
    """``random``, ``oracle``, ``pretrained:NAME`` (shipped with the package), or the greedy policy of a training
    run's folder (of the kind its config.json says), a learned one's networks on ``device``. ``config``: the
    evaluation's configuration (the run's own with the command line's overrides), whose ``learning`` a
    trial-and-error policy evaluates with (e.g. ``learning.learn_while_evaluating``) and whose ``imitation``
    decision rule a demonstration-trained one decides by (e.g. ``imitation.decision``); None: the run's own.
    ``checkpoint``: a run folder's weights of that training iteration, one of its kept checkpoints (None: its
    latest); the policy's ``iteration`` says which it has."""
    check_checkpoint(name, checkpoint)
    learning, imitation = (None, None) if config is None else (config.learning, config.imitation)
    if name.startswith(PRETRAINED):
        return load_pretrained(name, env, learning, device)
    if Path(name).is_dir():
        return load_run_policy(Path(name), env, learning, imitation, device, checkpoint)
    if name not in SCRIPTED:
        raise RomannetError(f"unknown policy '{name}': no run folder there, and not one of {', '.join(SCRIPTED)} "
                            f"or {PRETRAINED}NAME")
    return make_scripted_policy(name, env)


def check_checkpoint(name: str, checkpoint: int | None) -> None:
    """Refuse, in one line, a ``checkpoint`` asked of a policy that is not a training run's folder."""
    if checkpoint is not None and not Path(name).is_dir():
        raise RomannetError(f"--checkpoint needs a training run's folder as --policy, not {name!r}")


def policy_config_path(name: str) -> str | None:
    """The saved config.json of a run folder's (or a pretrained) policy, which the evaluation of that policy must
    start from (its workbench, action grid and model); None for the scripted policies. A folder without one is
    refused: it holds no training run."""
    if name.startswith(PRETRAINED):
        return str(pretrained_dir(name) / "config.json")
    if not Path(name).is_dir():
        return None
    if not (Path(name) / "config.json").is_file():
        raise RomannetError(f"{name} is no training run's folder: it holds no config.json")
    return str(Path(name) / "config.json")


def policy_label(name: str, checkpoint: int | None = None) -> str:
    """How records and tables name a policy: a run folder by its name (RUN-itN for its ``checkpoint`` of iteration
    N, so that the trials of two checkpoints are never taken for one policy's), ``pretrained:NAME`` as
    pretrained-NAME."""
    if name.startswith(PRETRAINED):
        return name.replace(":", "-")
    if not Path(name).is_dir():
        return name
    return Path(name).name if checkpoint is None else f"{Path(name).name}-it{checkpoint}"
