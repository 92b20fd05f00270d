"""align-box-corner: a box of random size (0.05-0.15 x 0.05-0.15 x 0.01-0.06 m) and an L-shaped corner marker
drawn on the table; slide the box into the corner, two of its edges along the marker's arms.

The marker's frame is the box's first valid pose: the box centred on it at its yaw, the box's (+x, +y) corner in
the marker's corner. Four poses fit (Ravens's): that one and the same turned half a turn, and the box turned a
quarter (or three quarters) of a turn, shifted so that the same corner meets the marker. Binary credit: the box
within 0.01 m and 15 degrees of any of the four. 3 pick-and-place pairs at most. As in Ravens, the marker is pure
green and the box brown at a random shade.

A box is the same box turned half a turn, and ours is one colour, so the goal's symmetry is half a turn (Ravens
keeps a whole turn and lists both halves among the four poses): the oracle then picks with the cup at the box's
yaw modulo half a turn, the same rotation for two scenes that look the same, and puts it down at whichever of the
two halves lies nearer. With a whole turn, look-alike scenes were picked at rotations half a turn apart, and a
place that reads only where the pick was (PAC-RoManNet's pick-cell mark) could not tell which of the two mirrored
place cells the held box needs.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet

from romannet.sim.shapes import Part, Shape, box_shape
from romannet.sim.workbench import Workbench
from romannet.tasks.ravens.base import RAVENS_GREEN, Goal, NoRoom, PoseGoal, RavensTask, Target, random_brown

#: Box sides drawn uniformly in these ranges (m): x, y, z.
BOX_SIZE = ((0.05, 0.15), (0.05, 0.15), (0.01, 0.06))
_ARM_WIDTH = 0.005  # m: the marker's lines
_ARM_LENGTH = 0.05  # m each arm runs along the box's edge from the corner (Ravens's: 55 mm with the corner square)
_MARKER_THICKNESS = 0.001  # m: flat on the table, drawn only (it does not collide)


def corner_marker(x: float, y: float) -> Shape:
    """The L marker of a box ``x`` by ``y`` (m): two lines just outside the box's (+x, +y) corner, along its
    edges; origin at the box's centre."""
    half_width, half_thickness = _ARM_WIDTH / 2, _MARKER_THICKNESS / 2
    reach = (_ARM_LENGTH + _ARM_WIDTH) / 2  # half an arm's length, the corner square included
    parts = (
        Part("box", offset=(x / 2 + _ARM_WIDTH - reach, y / 2 + half_width, 0.0),
             half_extents=(reach, half_width, half_thickness)),  # along the box's +y edge
        Part("box", offset=(x / 2 + half_width, y / 2 - _ARM_LENGTH / 2, 0.0),
             half_extents=(half_width, _ARM_LENGTH / 2, half_thickness)),  # along its +x edge
    )
    side = _ARM_LENGTH + _ARM_WIDTH
    return Shape("corner", (side, side, _MARKER_THICKNESS), parts)


def valid_poses(corner: Target, x: float, y: float) -> list[Target]:
    """The four box poses that fit the marker at ``corner`` (a box ``x`` by ``y``, m)."""
    shift = (x / 2 - y / 2, y / 2 - x / 2)  # the turned box's centre, so that its corner stays in the marker's
    return [corner, corner.compose(0.0, 0.0, math.pi),
            corner.compose(*shift, math.pi / 2), corner.compose(*shift, 3 * math.pi / 2)]


def _reach(x: float, y: float) -> float:
    """The radius (m) about the marker's origin that covers the marker and the box at any of its valid poses."""
    signs = np.array([(sx, sy) for sx in (-1, 1) for sy in (-1, 1)])
    corners = signs * (x / 2, y / 2)
    turned = signs * (y / 2, x / 2) + np.array((x / 2 - y / 2, y / 2 - x / 2))
    marker = np.array([(x / 2 + _ARM_WIDTH, y / 2 + _ARM_WIDTH)])
    return float(np.linalg.norm(np.concatenate([corners, turned, marker]), axis=1).max())


class AlignBoxCorner(RavensTask):
    """A random box into a corner marked on the table."""

    name = "align-box-corner"
    max_steps = 3
    revision = 4  # 2: half a turn of symmetry, Ravens's marker arms; 3: Ravens's marker green and box browns;
    # 4: the oracle turns the box the lesser way round

    def build(self, bench: Workbench) -> list[Goal]:
        x, y, z = (float(bench.rng.uniform(low, high)) for low, high in BOX_SIZE)
        brown = random_brown(bench.rng)
        corner = self.free_pose(bench, _reach(x, y))
        box = self.add_object(bench, box_shape("box", x, y, z), brown)
        if corner is None or box is None:
            raise NoRoom(f"{self.name}: no room for the corner and the box")
        marker = bench.scene.add_fixture(corner_marker(x, y), (corner.x, corner.y, 0.0), (0.0, 0.0, corner.yaw),
                                         RAVENS_GREEN)
        # Ravens's marker is only drawn: a box that lands a few millimetres over a line must not tilt on it.
        pybullet.setCollisionFilterGroupMask(marker.body, -1, 0, 0, physicsClientId=bench.scene.client)
        return [PoseGoal([box], valid_poses(corner, x, y), reward=1.0, symmetry=math.pi)]
