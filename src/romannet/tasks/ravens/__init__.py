"""The Ravens-10 tasks (Zeng et al. 2020), one per file, sharing :mod:`romannet.tasks.ravens.base`."""

from __future__ import annotations

from romannet.tasks.ravens.base import RavensTask
from romannet.tasks.ravens.place_red_in_green import PlaceRedInGreen
from romannet.tasks.ravens.stack_block_pyramid import StackBlockPyramid

#: Every Ravens task; a new task joins here (its name, environment id and oracle benchmark follow).
RAVENS_TASKS: tuple[type[RavensTask], ...] = (PlaceRedInGreen, StackBlockPyramid)

__all__ = ["RAVENS_TASKS", "RavensTask"]
