"""The configuration of a run: every layer's section, filled from a preset file and ``--set`` overrides.

Presets live in ``romannet/presets/<name>.toml``; a path to a TOML file of the same layout works too. The
resolved configuration is written beside every run (``config.json``) so that it can be reproduced exactly.

The workbench (``sim``) starts from the task's own (``Task.default_workbench``: the paper's for the paper's
tasks, Ravens's for the Ravens tasks) and the preset's ``[sim]`` tables override it key by key. Each preset is
made for one suite of tasks: ``cpu`` and ``paper`` for the paper's, ``ravens-cpu`` and ``ravens`` for the
Ravens tasks; a named preset of the other suite is refused. The command line's default is the task's CPU preset.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any, Literal

from romannet import typed_config
from romannet.envs.config import EnvConfig
from romannet.errors import RomannetError
from romannet.learning.config import ImitationConfig, LearningConfig, ModelConfig, TransporterConfig
from romannet.sim.config import WorkbenchConfig
from romannet.sim.workbench import check_clutter
from romannet.tasks import TASKS
from romannet.tasks.base import Task
from romannet.tasks.config import TaskConfig

#: The presets and the suite of tasks each is made for.
PRESET_SUITES = {"cpu": "paper", "paper": "paper", "ravens-cpu": "ravens", "ravens": "ravens"}
PRESETS = tuple(PRESET_SUITES)
#: The command line's default preset for each suite.
CPU_PRESETS = {"paper": "cpu", "ravens": "ravens-cpu"}


@dataclass(frozen=True)
class RunConfig:
    """All sections of a run's configuration."""

    preset: str = "paper"
    #: What made the run: ``romannet train`` (trial and error) or ``romannet train-demos`` (demonstrations).
    learner: Literal["trial-and-error", "demonstrations"] = "trial-and-error"
    sim: WorkbenchConfig = field(default_factory=WorkbenchConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    learning: LearningConfig = field(default_factory=LearningConfig)
    imitation: ImitationConfig = field(default_factory=ImitationConfig)
    transporter: TransporterConfig = field(default_factory=TransporterConfig)


def load_config(preset: str = "cpu", overrides: Iterable[str | tuple[str, Any]] = ()) -> RunConfig:
    """The preset ``preset`` (a name in PRESETS, a TOML path, or a run's saved config.json) with the overrides
    applied in order: each a ``key=value`` string (the value TOML, as ``--set`` gives it) or a ``(key, value)``
    pair. The overrides are parsed once and set on the preset's data, which is then built once."""
    data = _read_preset(preset)
    data.setdefault("preset", preset)
    assignments = [typed_config.parse_override(RunConfig, item) for item in overrides]
    task = _named_task(data, assignments)
    if task is not None:  # an unknown task is refused where the task is made, with the list of known ones
        data = {**data, "sim": _merged(typed_config.as_dict(task.default_workbench), data.get("sim", {}))}
    config = typed_config.build(RunConfig, typed_config.apply_overrides(RunConfig, data, assignments))
    if task is not None and PRESET_SUITES.get(preset, task.suite) != task.suite:
        raise RomannetError(f"preset '{preset}' is not made for task '{task.name}' (use one of "
                            f"{', '.join(name for name, suite in PRESET_SUITES.items() if suite == task.suite)})")
    if config.learning.pick_clearance and config.sim.gripper != "parallel-jaw":
        # the CPU preset's clearance is for its parallel jaws: off with another gripper, refused when asked for
        if any(_sets(item, "learning", "pick_clearance") for item in assignments):
            raise RomannetError(f"learning.pick_clearance is for the parallel-jaw gripper, not sim.gripper = "
                                f"{config.sim.gripper!r}")
        config = replace(config, learning=replace(config.learning, pick_clearance=False))
    if config.task.name == "clutter-removal":
        check_clutter(config.task.objects, config.sim.workspace, "task.objects (--objects)")
    return config


def default_preset(task: str | None) -> str:
    """The command line's preset for ``task`` when none is given: its suite's CPU preset (``cpu`` without one)."""
    return CPU_PRESETS[TASKS[task].suite] if task in TASKS else "cpu"


def _read_preset(preset: str) -> dict[str, Any]:
    """The data of a preset name, a TOML file or a saved config.json."""
    if preset.endswith(".json"):
        try:
            data = json.loads(Path(preset).read_text())
        except FileNotFoundError:
            raise RomannetError(f"config file not found: {preset}") from None
        except json.JSONDecodeError as exc:
            raise RomannetError(f"config file {preset} is not valid JSON: {exc}") from None
        # a run's saved config.json also says what wrote it, which is no configuration
        return typed_config.without_provenance(data) if isinstance(data, dict) else data
    if preset in PRESETS:
        return typed_config.load_toml(Path(str(resources.files("romannet") / "presets" / f"{preset}.toml")))
    if preset.endswith(".toml"):
        return typed_config.load_toml(Path(preset))
    raise RomannetError(f"unknown preset '{preset}' (expected one of {', '.join(PRESETS)} or a .toml file)")


def _sets(item: typed_config.Override, table: str, key: str) -> bool:
    """Whether the override ``item`` sets ``table.key``, by its dotted key or within the whole table."""
    return item.path == (table, key) or (item.path == (table,) and isinstance(item.value, Mapping)
                                         and key in item.value)


def _named_task(data: Mapping[str, Any], overrides: list[typed_config.Override]) -> type[Task] | None:
    """The task the configuration names (the last override of ``task.name`` or of the ``task`` table, else the
    preset's), or None where the name is unknown or not a name (the build or the task refuses it)."""
    table = data.get("task", {})
    for item in overrides:
        if item.path == ("task",):
            table = item.value
        elif item.path == ("task", "name") and isinstance(table, Mapping):
            table = {**table, "name": item.value}
    name = table.get("name", TaskConfig.name) if isinstance(table, Mapping) else None
    return TASKS.get(name) if isinstance(name, str) else None


def _merged(base: dict, changes: object) -> object:
    """``base`` with the tables of ``changes`` merged in key by key (anything else in ``changes`` replaces)."""
    if not isinstance(changes, dict):
        return changes
    merged = dict(base)
    for key, value in changes.items():
        merged[key] = _merged(base[key], value) if isinstance(base.get(key), dict) else value
    return merged
