"""The configuration of a run: every layer's section, filled from a preset file and ``--set`` overrides.

Presets live in ``romannet/presets/<name>.toml``; a path to a TOML file of the same layout works too. The
resolved configuration is written beside every run (``config.json``) so that it can be reproduced exactly.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from romannet import typed_config
from romannet.envs.config import EnvConfig
from romannet.errors import RomannetError
from romannet.learning.config import LearningConfig, ModelConfig
from romannet.sim.config import WorkbenchConfig
from romannet.tasks.config import TaskConfig

PRESETS = ("cpu", "paper")


@dataclass(frozen=True)
class RunConfig:
    """All sections of a run's configuration."""

    preset: str = "paper"
    sim: WorkbenchConfig = field(default_factory=WorkbenchConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    learning: LearningConfig = field(default_factory=LearningConfig)


def load_config(preset: str = "cpu", overrides: tuple[str, ...] | list[str] = ()) -> RunConfig:
    """The preset ``preset`` (a name in PRESETS, a TOML path, or a run's saved config.json) with ``key=value``
    overrides applied."""
    if preset.endswith(".json"):
        try:
            data = json.loads(Path(preset).read_text())
        except FileNotFoundError:
            raise RomannetError(f"config file not found: {preset}") from None
        except json.JSONDecodeError as exc:
            raise RomannetError(f"config file {preset} is not valid JSON: {exc}") from None
    elif preset in PRESETS:
        data = typed_config.load_toml(Path(str(resources.files("romannet") / "presets" / f"{preset}.toml")))
    elif preset.endswith(".toml"):
        data = typed_config.load_toml(Path(preset))
    else:
        raise RomannetError(f"unknown preset '{preset}' (expected one of {', '.join(PRESETS)} or a .toml file)")
    data.setdefault("preset", preset)
    config = typed_config.build(RunConfig, data)
    for assignment in overrides:
        config = typed_config.override(config, assignment)
    return config
