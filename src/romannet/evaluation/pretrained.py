"""Pretrained policies shipped in the package: ``--policy pretrained:NAME``.

A pretrained policy is a folder ``romannet/pretrained/NAME/`` holding the ``config.json`` of the training run
that made it and its final weights as ``model.safetensors`` (nothing else of the checkpoint: no optimiser, no
replay), so that it fits in a few MB. ``export_pretrained`` writes one from a finished run; the run's record in
benchmarks/results/ says how it was trained and how it scored.
"""

from __future__ import annotations

import json
import shutil
from importlib.resources import files
from pathlib import Path

import safetensors.torch
import torch
from safetensors import SafetensorError

from romannet.envs.manipulation import ManipulationEnv
from romannet.errors import RomannetError
from romannet.evaluation.policies import GreedyPolicy
from romannet.learning.checkpoint import load_checkpoint, model_difference
from romannet.learning.config import LearningConfig, ModelConfig
from romannet.typed_config import build

#: ``--policy pretrained:NAME`` names a policy shipped with the package.
PRETRAINED = "pretrained:"
WEIGHTS = "model.safetensors"
CONFIG = "config.json"


def pretrained_root() -> Path:
    """The package's folder of pretrained policies."""
    return Path(str(files("romannet") / "pretrained"))


def available() -> list[str]:
    """Names of the shipped pretrained policies."""
    root = pretrained_root()
    return sorted(p.name for p in root.iterdir() if (p / WEIGHTS).exists()) if root.is_dir() else []


def pretrained_dir(name: str) -> Path:
    """The folder of ``pretrained:NAME``; a name that is not shipped is refused with the list of those that are."""
    short = name.removeprefix(PRETRAINED)
    folder = pretrained_root() / short
    if not (folder / WEIGHTS).exists() or not (folder / CONFIG).exists():
        raise RomannetError(f"no pretrained policy {short!r}; shipped: {', '.join(available()) or 'none'}")
    return folder


def load_pretrained(name: str, env: ManipulationEnv, learning: LearningConfig | None = None) -> GreedyPolicy:
    """The greedy policy of ``pretrained:NAME`` on ``env`` (built from the policy's own config.json; ``learning``
    replaces its learning settings)."""
    folder = pretrained_dir(name)
    saved = json.loads((folder / CONFIG).read_text())
    model = build(ModelConfig, saved.get("model", {}), "model")
    policy = GreedyPolicy(env, model, {}, learning or build(LearningConfig, saved.get("learning", {}), "learning"))
    try:
        weights = safetensors.torch.load_file(folder / WEIGHTS)
    except (SafetensorError, OSError) as exc:
        raise RomannetError(f"{folder / WEIGHTS} does not load: {exc}") from None
    problem = model_difference(weights, policy.model.state_dict())
    if problem is not None:
        raise RomannetError(f"{folder / WEIGHTS} does not fit the model its config.json describes: {problem}")
    policy.weights = weights
    return policy


def export_pretrained(run_dir: Path, out_dir: Path) -> Path:
    """Write the final weights and config.json of the training run ``run_dir`` as a pretrained policy folder."""
    weights = load_checkpoint(run_dir).model
    out_dir.mkdir(parents=True, exist_ok=True)
    safetensors.torch.save_file({k: v.contiguous() for k, v in weights.items() if isinstance(v, torch.Tensor)},
                                out_dir / WEIGHTS)
    shutil.copyfile(run_dir / CONFIG, out_dir / CONFIG)
    for name in (WEIGHTS, CONFIG):
        (out_dir / name).chmod(0o644)  # package data, readable by everyone
    return out_dir
