"""Pretrained policies shipped in the package: ``--policy pretrained:NAME``.

A pretrained policy is a folder ``romannet/pretrained/NAME/`` holding the ``config.json`` of the training run
that made it and its final weights as ``model.safetensors`` (nothing else of the checkpoint: no optimiser, no
replay), so that it fits in a few MB, and its model card ``card.json``: what it was trained on, with which command
and budget, the metrics its record in benchmarks/results/ holds, and its licence (``romannet info pretrained:NAME``
prints it). ``export_pretrained`` writes one from a finished run, the card from the run's record when given one.
"""

from __future__ import annotations

import json
import shutil
from importlib.resources import files
from pathlib import Path
from typing import Any

import safetensors.torch
import torch
from safetensors import SafetensorError

from romannet.envs.manipulation import ManipulationEnv
from romannet.errors import RomannetError
from romannet.evaluation.policies import GreedyPolicy
from romannet.learning.checkpoint import load_checkpoint, model_difference
from romannet.learning.config import LearningConfig, ModelConfig
from romannet.tasks.config import TaskConfig
from romannet.typed_config import build

#: ``--policy pretrained:NAME`` names a policy shipped with the package.
PRETRAINED = "pretrained:"
WEIGHTS = "model.safetensors"
CONFIG = "config.json"
CARD = "card.json"
#: The licence of the shipped weights: the project's.
LICENCE = "MIT"
#: What a card keeps of each evaluation of its record.
CARD_METRICS = ("task", "runs", "completion_rate", "pick_success_rate", "action_efficiency", "cases_fully_completed",
                "command")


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


def load_pretrained(name: str, env: ManipulationEnv, learning: LearningConfig | None = None,
                    device: str | torch.device = "auto") -> GreedyPolicy:
    """The greedy policy of ``pretrained:NAME`` on ``env``, its networks on ``device`` (built from the policy's own
    config.json; ``learning`` replaces its learning settings)."""
    folder = pretrained_dir(name)
    saved = json.loads((folder / CONFIG).read_text())
    model = build(ModelConfig, saved.get("model", {}), "model")
    policy = GreedyPolicy(env, model, {}, learning or build(LearningConfig, saved.get("learning", {}), "learning"),
                          device)
    try:
        weights = safetensors.torch.load_file(folder / WEIGHTS)
    except (SafetensorError, OSError) as exc:
        raise RomannetError(f"{folder / WEIGHTS} does not load: {exc}") from None
    problem = model_difference(weights, policy.model.state_dict())
    if problem is not None:
        raise RomannetError(f"{folder / WEIGHTS} does not fit the model its config.json describes: {problem}")
    policy.weights = weights
    return policy


def export_pretrained(run_dir: Path, out_dir: Path, record: Path | None = None) -> Path:
    """Write the final weights and config.json of the training run ``run_dir`` as a pretrained policy folder, and
    its model card from ``record`` (the run's benchmark record, benchmarks/results/*.json) when given."""
    weights = load_checkpoint(run_dir).model
    out_dir.mkdir(parents=True, exist_ok=True)
    safetensors.torch.save_file({k: v.contiguous() for k, v in weights.items() if isinstance(v, torch.Tensor)},
                                out_dir / WEIGHTS)
    shutil.copyfile(run_dir / CONFIG, out_dir / CONFIG)
    names = [WEIGHTS, CONFIG]
    if record is not None:
        write_card(out_dir, record)
        names.append(CARD)
    for name in names:
        (out_dir / name).chmod(0o644)  # package data, readable by everyone
    return out_dir


def write_card(folder: Path, record: Path) -> Path:
    """The model card of the pretrained policy in ``folder`` (its config.json says the task and the model) from the
    benchmark record of the run that made it."""
    config = json.loads((folder / CONFIG).read_text())
    task = build(TaskConfig, config.get("task", {}), "task")
    try:
        data = json.loads(record.read_text())
        results = data["results"]
        card = {
            "policy": PRETRAINED + folder.name,
            "experiment": results["experiment"],
            "task": {"name": task.name, **task.options()},
            "method": config["learning"]["method"],
            "model": config["model"],
            "training": {"command": results["train_command"], "iterations": results["iterations"],
                         "seed": results["seed"], "wall_time_s": results.get("training_wall_time_s"),
                         "date": data.get("date"), "machine": data.get("machine")},
            "metrics": {name: {key: summary[key] for key in CARD_METRICS if key in summary}
                        for name, summary in results["evaluations"].items()},
            "record": f"benchmarks/results/{record.name}",
            "licence": LICENCE,
        }
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise RomannetError(f"{record} is not a training run's benchmark record: {exc!r}") from None
    (folder / CARD).write_text(json.dumps(card, indent=2) + "\n")
    return folder / CARD


def read_card(name: str) -> dict[str, Any]:
    """The model card of ``pretrained:NAME``."""
    path = pretrained_dir(name) / CARD
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise RomannetError(f"{PRETRAINED}{name.removeprefix(PRETRAINED)} has no model card ({CARD})") from None
    except ValueError as exc:
        raise RomannetError(f"{path} is not JSON: {exc}") from None


def format_card(card: dict[str, Any]) -> str:
    """The model card as ``romannet info`` prints it."""
    training = card["training"]
    options = ", ".join(f"{key} {value}" for key, value in card["task"].items() if key != "name")
    machine = training.get("machine") or {}
    lines = [
        f"{card['policy']}: {card['method']} (PAC-RoManNet, {card['model']['channels']} channels) trained on "
        f"{card['task']['name']}" + (f" ({options})" if options else ""),
        f"  trained with: {training['command']}",
        f"  budget: {training['iterations']} iterations, seed {training['seed']}, {training['wall_time_s']} s on "
        f"{machine.get('cpu', 'an unrecorded machine')} ({machine.get('cores', '?')} cores), {training['date']}",
        f"  recorded metrics ({card['record']}):",
    ]
    for name, metrics in card["metrics"].items():
        lines.append(f"    {name}: {metrics['runs']} trials, completion {metrics['completion_rate']:.1%}, pick "
                     f"success {metrics['pick_success_rate']:.1%}, action efficiency "
                     f"{metrics['action_efficiency']:.1%}")
    lines.append(f"  licence: {card['licence']}")
    return "\n".join(lines)
