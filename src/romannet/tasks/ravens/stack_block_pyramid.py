"""stack-block-pyramid: a stand of 3 plates (fixtures, light to dark brown, as Ravens's) and 6 blocks (4 cm); build
a 3-2-1 pyramid on the stand in rainbow order: purple, blue and green at the bottom (any order), yellow and orange
in the middle, red on top.

Credit, one row after the other: 1/2 for the bottom row (1/6 a block), then 1/3 for the middle (1/6 a block),
then 1/6 for the top; a block counts within 0.01 m in xy and 15 degrees (modulo 90) of its place. 12
pick-and-place pairs at most.
"""

from __future__ import annotations

import math

from romannet.sim.shapes import box_shape
from romannet.sim.workbench import Workbench
from romannet.tasks.ravens.base import RAVENS_COLORS, STAND_BROWNS, Goal, NoRoom, PoseGoal, RavensTask
from romannet.tasks.ravens.objects import BLOCK

_PLATE = 0.05  # m a side
_PLATE_THICKNESS = 0.005  # m
#: One of the stand's three plates; they lie in a row along the stand's y axis, 0.05 x 0.15 x 0.005 m in all.
PLATE = box_shape("stand-plate", _PLATE, _PLATE, _PLATE_THICKNESS)
_PLATES_Y = (-_PLATE, 0.0, _PLATE)  # m, the plates' centres in the stand's frame
#: The rows, bottom first: (colours, places (x, y) in the stand's frame, m, reward).
ROWS = (
    (("purple", "blue", "green"), ((0.0, -0.05), (0.0, 0.0), (0.0, 0.05)), 1 / 2),
    (("yellow", "orange"), ((0.0, -0.025), (0.0, 0.025)), 1 / 3),
    (("red",), ((0.0, 0.0),), 1 / 6),
)


class StackBlockPyramid(RavensTask):
    """A 3-2-1 pyramid of blocks on a stand."""

    name = "stack-block-pyramid"
    max_steps = 12
    revision = 2  # 2: Ravens's stand of three browns, Ravens's red, the oracle's lesser turn

    def build(self, bench: Workbench) -> list[Goal]:
        base = self.free_pose(bench, math.hypot(_PLATE / 2, 3 * _PLATE / 2))
        if base is None:
            raise NoRoom(f"{self.name}: no room for the stand")
        for y, color in zip(_PLATES_Y, STAND_BROWNS, strict=True):  # Ravens's stand.urdf
            plate = base.compose(0.0, y)
            bench.scene.add_fixture(PLATE, (plate.x, plate.y, 0.0), (0.0, 0.0, base.yaw), color)
        rows = [[self.add_object(bench, BLOCK, RAVENS_COLORS[color]) for color in colors] for colors, _, _ in ROWS]
        if any(None in row for row in rows):
            raise NoRoom(f"{self.name}: no room for the blocks")
        return [
            PoseGoal(blocks, [base.compose(x, y) for x, y in places], reward=reward, symmetry=math.pi / 2)
            for blocks, (_, places, reward) in zip(rows, ROWS, strict=True)
        ]
