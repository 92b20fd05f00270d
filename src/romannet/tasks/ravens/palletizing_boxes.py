"""palletizing-boxes: a pallet (0.30 x 0.25 m, a fixture) at one end of the workspace and 18 boxes
(0.09 x 0.0567 x 0.0567 m, Ravens's) lying apart over the other end; stack them on the pallet, 3 layers of 6
boxes 2.5 cm apart, each layer turned a quarter turn from the one below.

Credit: the fraction of the boxes' volume (their sample points) over the pallet, whatever the stack looks like
(Ravens's zone goal). 30 pick-and-place pairs at most. The oracle fills the stack's places in order, bottom
layer first, each with a box not yet in a place.
"""

from __future__ import annotations

import math

import numpy as np

from romannet.sim.scene import SceneObject
from romannet.sim.shapes import COLORS, box_shape
from romannet.sim.workbench import Workbench
from romannet.tasks.ravens.base import Goal, PoseGoal, RavensTask, Target, ZoneGoal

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
_PALLET_REACH = math.hypot(*PALLET_SIZE) / 2  # m: the pallet's footprint at any yaw
_CELL = 0.115  # m: the boxes start one to a cell of a grid this fine (wider than a box's diagonal, 0.107 m)
_CELLS = (4, 5)  # cells of that grid along x and y, at the far end from the pallet
_EDGE = 0.01  # m between the grid and the workspace's edges
_JITTER = 0.004  # m: a box starts this far at most from its cell's centre
_FILLED = 0.02  # m in xy and in height: a box this near a place fills it (for the oracle)
_BROWNS = ("brown", "orange", "yellow")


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
    """18 boxes stacked on a pallet in transposed layers."""

    name = "palletizing-boxes"
    max_steps = 30

    def build(self, bench: Workbench) -> list[Goal]:
        rng = bench.rng
        side = 1.0 if rng.random() < 0.5 else -1.0  # the pallet at the +y or the -y end
        workspace = bench.config.workspace
        centre_x = workspace.center[0] + float(rng.uniform(-0.05, 0.05))
        pallet = Target(centre_x, side * (workspace.y[1] - _PALLET_REACH), float(rng.uniform(0.0, 2 * math.pi)))
        bench.scene.add_fixture(PALLET, (pallet.x, pallet.y, 0.0), (0.0, 0.0, pallet.yaw), COLORS["grey"])
        cells = [(workspace.x[0] + _EDGE + (i + 0.5) * _CELL, -side * (workspace.y[1] - _EDGE - (j + 0.5) * _CELL))
                 for i in range(_CELLS[0]) for j in range(_CELLS[1])]
        self.boxes: list[SceneObject] = []
        for k, cell in enumerate(rng.permutation(len(cells))[:BOXES]):
            x, y = np.array(cells[int(cell)]) + rng.uniform(-_JITTER, _JITTER, size=2)
            yaw = float(rng.uniform(0.0, math.pi))
            self.boxes.append(bench.scene.spawn(BOX, (float(x), float(y), 0.0), (0.0, 0.0, yaw),
                                                COLORS[_BROWNS[k % len(_BROWNS)]]))
        self.places = stack_places(pallet)
        return [ZoneGoal(self.boxes, [place for place, _ in self.places], reward=1.0, symmetry=math.pi,
                         zone=pallet, size=PALLET_SIZE)]

    def oracle_goal(self, bench: Workbench) -> Goal:
        """The first empty place of the stack, for any box not in a place (the held one included)."""
        filled = [any(self._fills(bench, box, place, z) for box in self.boxes) for place, z in self.places]
        loose = [box for box in self.boxes if not any(self._fills(bench, box, place, z) for place, z in self.places)]
        empty = [place for (place, _), full in zip(self.places, filled, strict=True) if not full]
        if not loose or not empty:
            return super().oracle_goal(bench)
        return PoseGoal(loose, [empty[0]], reward=1.0, symmetry=math.pi)

    def _fills(self, bench: Workbench, box: SceneObject, place: Target, z: float) -> bool:
        position, _ = bench.scene.pose(box)
        return math.hypot(position[0] - place.x, position[1] - place.y) <= _FILLED and abs(position[2] - z) <= _FILLED
