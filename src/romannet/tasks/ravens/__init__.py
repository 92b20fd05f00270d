"""The Ravens-10 tasks (Zeng et al. 2020), one per file, sharing :mod:`romannet.tasks.ravens.base`."""

from __future__ import annotations

from romannet.tasks.ravens.align_box_corner import AlignBoxCorner
from romannet.tasks.ravens.assembling_kits import AssemblingKits
from romannet.tasks.ravens.base import RavensTask
from romannet.tasks.ravens.block_insertion import BlockInsertion
from romannet.tasks.ravens.manipulating_rope import ManipulatingRope
from romannet.tasks.ravens.packing_boxes import PackingBoxes
from romannet.tasks.ravens.palletizing_boxes import PalletizingBoxes
from romannet.tasks.ravens.place_red_in_green import PlaceRedInGreen
from romannet.tasks.ravens.stack_block_pyramid import StackBlockPyramid
from romannet.tasks.ravens.sweeping_piles import SweepingPiles
from romannet.tasks.ravens.towers_of_hanoi import TowersOfHanoi

#: Every Ravens task; a new task joins here (its name, environment id and oracle benchmark follow).
RAVENS_TASKS: tuple[type[RavensTask], ...] = (PlaceRedInGreen, StackBlockPyramid, AlignBoxCorner, BlockInsertion,
                                              PalletizingBoxes, TowersOfHanoi,
                                              SweepingPiles, PackingBoxes,
                                              AssemblingKits, ManipulatingRope)

__all__ = ["RAVENS_TASKS", "RavensTask"]
