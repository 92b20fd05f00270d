"""palletizing-boxes: a pallet (0.30 x 0.25 m, a fixture) at a fixed place on the workspace's +y half and 18 boxes
(0.09 x 0.0567 x 0.0567 m, Ravens's) that come one at a time; stack them on the pallet, 3 layers of 6 boxes 2.5 cm
apart, each layer turned a quarter turn from the one below.

Ravens's supply: a box appears at a fixed spot of the -y half, at a random yaw, whenever no box lies on that half
(at the start, and after any place or push that leaves the half empty), until all 18 have come. The boxes still to come
wait on the table beyond the workspace's +x edge, outside the map and the action grid.

Credit: the fraction of the boxes' volume (their sample points) over the pallet, whatever the stack looks like
(Ravens's zone goal). 30 pick-and-place pairs at most. The oracle fills the stack's places in order, bottom
layer first, each with a box not yet in a place.
"""

from __future__ import annotations

import math

from romannet.sim.scene import SceneObject
from romannet.sim.shapes import box_shape
from romannet.sim.workbench import Outcome, Workbench
from romannet.tasks.base import Judgement
from romannet.tasks.ravens.base import Goal, PoseGoal, RavensTask, Target, ZoneGoal, random_brown

PALLET_SIZE = (0.30, 0.25)  # m, x and y in the pallet's frame
_PALLET_HEIGHT = 0.015  # m
#: Ravens's box: its stack is a 0.19 m cube of 2 x 3 x 3 boxes 1 cm apart.
BOX = box_shape("box", 0.09, 0.17 / 3, 0.17 / 3)
# m between neighbouring boxes of a layer: at 18 rotations a place turns a box up to 10 degrees off its place's
# yaw, which widens it by up to 7.4 mm a side; Ravens's 1 cm would make neighbours collide.
_STACK_GAP = 0.025
_ACROSS, _ALONG = 2, 3  # boxes of a layer: 2 along their long side, 3 along their short one
_LAYERS = 3
PALLET = box_shape("pallet", *PALLET_SIZE, _PALLET_HEIGHT)
BOXES = _ACROSS * _ALONG * _LAYERS
#: Ravens's poses from the workspace's centre (m): the pallet's, unturned, and the spot where each box appears.
PALLET_OFFSET, SUPPLY_OFFSET = (0.0, 0.25), (0.0, -0.25)
#: The waiting boxes' spots beyond the workspace's +x edge (m: the first column's distance from it, the columns'
#: and the rows' spacing), long side along x, clear of the edge and of each other, and on the Ravens workspace's
#: table (which reaches 0.276 m beyond the edge).
_WAIT_FROM_EDGE, _WAIT_COLUMNS, _WAIT_ROWS = 0.07, 0.12, 0.11
_FILLED = 0.02  # m in xy and in height: a box this near a place fills it (for the oracle)
#: Ravens's pallet (``pallet/pallet.urdf``): light wood.
PALLET_COLOR = (0.8706, 0.7216, 0.5294)


def stack_places(pallet: Target) -> list[tuple[Target, float]]:
    """The 18 places of the stack on ``pallet``, bottom layer first: (pose, height of the box's centre, m).
    Even layers have the boxes' long sides along the pallet's y, the odd layer along its x."""
    length, width, height = BOX.size
    places = []
    for layer in range(_LAYERS):
        turned = layer % 2 == 0
        columns, rows = (_ALONG, _ACROSS) if turned else (_ACROSS, _ALONG)
        step_x, step_y = (width, length) if turned else (length, width)
        z = _PALLET_HEIGHT + (layer + 0.5) * height
        for row in range(rows):
            for column in range(columns):
                x = (column - (columns - 1) / 2) * (step_x + _STACK_GAP)
                y = (row - (rows - 1) / 2) * (step_y + _STACK_GAP)
                places.append((pallet.compose(x, y, math.pi / 2 if turned else 0.0), z))
    return places


class PalletizingBoxes(RavensTask):
    """18 boxes, supplied one at a time, stacked on a pallet in transposed layers."""

    name = "palletizing-boxes"
    max_steps = 30
    revision = 4  # 2: Ravens's fixed pallet and one box at a time; 3: Ravens's light-wood pallet; 4: Ravens's
    # boxes at random shades of brown, the oracle's lesser turn

    def build(self, bench: Workbench) -> list[Goal]:
        workspace = bench.config.workspace
        cx, cy = workspace.center
        pallet = Target(cx + PALLET_OFFSET[0], cy + PALLET_OFFSET[1], 0.0)
        self.supply = Target(cx + SUPPLY_OFFSET[0], cy + SUPPLY_OFFSET[1])
        bench.scene.add_fixture(PALLET, (pallet.x, pallet.y, 0.0), (0.0, 0.0, pallet.yaw), PALLET_COLOR)
        rows = -(-BOXES // 2)
        spots = [(workspace.x[1] + _WAIT_FROM_EDGE + column * _WAIT_COLUMNS, cy + (row - (rows - 1) / 2) * _WAIT_ROWS)
                 for row in range(rows) for column in range(2)]
        self.boxes: list[SceneObject] = [bench.scene.spawn(BOX, (x, y, 0.0), (0.0, 0.0, 0.0), random_brown(bench.rng))
                                         for x, y in spots[:BOXES]]  # Ravens's color_random_brown
        self._waiting = list(self.boxes)
        self._supply_box(bench)
        self.places = stack_places(pallet)
        return [ZoneGoal(self.boxes, [place for place, _ in self.places], reward=1.0, symmetry=math.pi,
                         zone=pallet, size=PALLET_SIZE)]

    def judge(self, bench: Workbench, outcome: Outcome) -> Judgement:
        """The base's judgement, then, with nothing held (Ravens's step is a pick and its place), the next box
        brought where none is left on the supply's half."""
        judgement = super().judge(bench, outcome)
        if not judgement.done and bench.held_object() is None:
            self._supply_box(bench)
        return judgement

    def oracle_goal(self, bench: Workbench) -> Goal:
        """The first empty place of the stack, for any box come and not in a place (the held one included)."""
        come = self._come()
        filled = [any(self._fills(bench, box, place, z) for box in come) for place, z in self.places]
        loose = [box for box in come if not any(self._fills(bench, box, place, z) for place, z in self.places)]
        empty = [place for (place, _), full in zip(self.places, filled, strict=True) if not full]
        if not loose or not empty:
            return super().oracle_goal(bench)
        return PoseGoal(loose, [empty[0]], reward=1.0, symmetry=math.pi)

    def _supply_box(self, bench: Workbench) -> None:
        """Bring the next waiting box to the supply spot at a random yaw if no box lies on the supply's half of the
        workspace (Ravens's rule)."""
        if not self._waiting:
            return
        centre_y = bench.config.workspace.center[1]
        if any(bench.scene.in_workspace(box) and bench.scene.pose(box)[0][1] < centre_y for box in self._come()):
            return
        box = self._waiting.pop(0)
        bench.move(box, self.supply.x, self.supply.y, float(bench.rng.uniform(0.0, 2 * math.pi)))

    def _come(self) -> list[SceneObject]:
        """The boxes brought to the supply spot so far."""
        return [box for box in self.boxes if box not in self._waiting]

    def _fills(self, bench: Workbench, box: SceneObject, place: Target, z: float) -> bool:
        position, _ = bench.scene.pose(box)
        return math.hypot(position[0] - place.x, position[1] - place.y) <= _FILLED and abs(position[2] - z) <= _FILLED
