"""The simulated tasks, one per file, sharing :mod:`romannet.tasks.base`: the paper's three and its real-world bin
picking here, the Ravens-10 tasks in :mod:`romannet.tasks.ravens`."""

from __future__ import annotations

from typing import Any

import romannet.sim  # noqa: F401  (first: it imports pybullet without its banner, before tasks.base does)
from romannet.errors import RomannetError
from romannet.tasks.base import Judgement, Task, WorldAction
from romannet.tasks.bin_picking import BinPicking
from romannet.tasks.block_stacking import BlockStacking
from romannet.tasks.challenging_arrangements import ChallengingArrangements
from romannet.tasks.clutter_removal import ClutterRemoval
from romannet.tasks.ravens import RAVENS_TASKS

TASKS: dict[str, type[Task]] = {
    task.name: task for task in (ClutterRemoval, ChallengingArrangements, BlockStacking, BinPicking, *RAVENS_TASKS)
}


def make_task(name: str, **options: Any) -> Task:
    """The task called ``name`` with its options (objects=, cases=, goal_height=); None options are dropped."""
    if name not in TASKS:
        raise RomannetError(f"unknown task '{name}' (expected one of {', '.join(TASKS)})")
    try:
        return TASKS[name](**{k: v for k, v in options.items() if v is not None})
    except (TypeError, ValueError) as exc:
        raise RomannetError(f"task '{name}': {exc}") from None


__all__ = ["TASKS", "Judgement", "Task", "WorldAction", "make_task"]
