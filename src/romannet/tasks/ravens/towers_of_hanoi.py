"""towers-of-hanoi: a stand (a 0.12 x 0.36 x 0.01 m base with 3 rods 0.12 m apart along it, 0.05 m tall) and 3
disks (rings of outer radius 0.03, 0.035 and 0.04 m across flats, 0.01 m thick, round a hole 0.014 m across flats:
Ravens's hanoi/disk0-2.obj, round there, its hole an octagon 13.9 mm across flats to PyBullet's convex pieces)
stacked on the first rod, the largest at the bottom; move the tower to the third rod, never a disk onto a smaller
one.

The base is three 0.12 m squares, one under each rod, light brown under the first, brown under the second and dark
brown under the third (Ravens's stand). The stand's yaw is drawn over the whole turn, and a stand of one colour
looks the same turned half a turn, with its first and third rods swapped: the state before the 2nd move (the two
larger disks on the first rod, the smallest on the third) would then look like the state before the 7th (the
smallest on the first, the two larger on the third), which call for different moves. Only the colours tell the
rods' order.

Credit (Ravens's): the 7 moves of the optimal solution, one after the other, 1/7 each; a move counts once its
disk's centre is within 0.01 m in xy of its rod (a disk around a rod always is: the hole leaves 9 mm of play).
14 pick-and-place pairs at most. The oracle makes the optimal moves, picking each disk beside its rod.
"""

from __future__ import annotations

import math

import numpy as np

from romannet.sim.grippers import SuctionCup
from romannet.sim.scene import SceneObject
from romannet.sim.shapes import Part, Shape, box_shape
from romannet.sim.workbench import Workbench
from romannet.tasks.ravens.base import (
    RAVENS_COLORS,
    STAND_BROWNS,
    Goal,
    NoRoom,
    PoseGoal,
    RavensTask,
    Target,
    planar_pose,
    visible_cells,
)
from romannet.tasks.ravens.objects import ring_shape

_BASE = (0.12, 0.36, 0.01)  # m: x, y, thickness (Ravens's stand)
_ROD_SPACING = 0.12  # m along the base's y axis
_ROD_RADIUS = 0.005  # m
_ROD_LENGTH = 0.05  # m above the base (Ravens's stand.urdf)
_HOLE = 0.014  # m from a disk's centre to its hole's side (across flats; see the module docstring)
_DISK_THICKNESS = 0.01  # m (Ravens's)
#: Outer radii (m, across flats), smallest disk first.
DISK_RADII = (0.03, 0.035, 0.04)
#: Heights (m) above the table: the base's top, the full tower's and the rods' tops.
BASE_TOP, TOWER_TOP, ROD_TOP = _BASE[2], _BASE[2] + len(DISK_RADII) * _DISK_THICKNESS, _BASE[2] + _ROD_LENGTH
#: The disks' colours (``RAVENS_COLORS`` names), smallest disk first.
DISK_COLORS = ("red", "yellow", "green")  # Ravens's disk0-2.urdf
#: Picks stay this far (m) from every rod's axis and from the disk's centre: the whole cup comes down beside the rod
#: now, and beside the next rod when the grid lands the disk there a few millimetres off. A thin suction tip (the
#: Ravens workbench's) holds nearer the rod too, but where the rod stands more than the tip's length above the disk
#: (a disk alone on its rod) the cup above the tip meets the rod's top.
_CUP_CLEARANCE = SuctionCup.radius + _ROD_RADIUS + 0.005

SECTION = box_shape("hanoi-base", _BASE[0], _ROD_SPACING, _BASE[2])  # one rod's square of the base
ROD = Shape("rod", (2 * _ROD_RADIUS, 2 * _ROD_RADIUS, _ROD_LENGTH),
            (Part("cylinder", radius=_ROD_RADIUS, length=_ROD_LENGTH),))
DISKS = tuple(ring_shape(f"disk-{k}", _HOLE, radius - _HOLE, _DISK_THICKNESS) for k, radius in enumerate(DISK_RADII))


def hanoi_moves(disks: int, source: int, spare: int, goal: int) -> list[tuple[int, int]]:
    """The optimal moves (disk, rod) that carry a tower of ``disks`` from rod ``source`` to rod ``goal``; disk 0
    is the smallest."""
    if disks == 0:
        return []
    before = hanoi_moves(disks - 1, source, goal, spare)  # the smaller disks out of the way, onto the spare rod
    after = hanoi_moves(disks - 1, spare, source, goal)  # and back on top of the largest
    return [*before, (disks - 1, goal), *after]


class TowersOfHanoi(RavensTask):
    """A tower of 3 disks from the first rod to the third."""

    name = "towers-of-hanoi"
    max_steps = 14
    revision = 4  # 2: the stand's three colours; 3: Ravens's brown rods and green largest disk; 4: Ravens's red,
    # Ravens's thinner disks with a wider hole, and shorter rods

    def __init__(self) -> None:
        super().__init__()
        self.rods: list[Target] = []  # this episode's rod axes, first to third

    def build(self, bench: Workbench) -> list[Goal]:
        stand = self.free_pose(bench, math.hypot(_BASE[0] / 2, _BASE[1] / 2))
        if stand is None:
            raise NoRoom(f"{self.name}: no room for the stand")
        scene = bench.scene
        self.rods = [stand.compose(0.0, (k - 1) * _ROD_SPACING) for k in range(3)]
        for rod, color in zip(self.rods, STAND_BROWNS, strict=True):  # the rods' order, seen
            scene.add_fixture(SECTION, (rod.x, rod.y, 0.0), (0.0, 0.0, stand.yaw), color)
            scene.add_fixture(ROD, (rod.x, rod.y, _BASE[2]), (0.0, 0.0, 0.0), RAVENS_COLORS["brown"])  # Ravens's
        first = self.rods[0]
        disks = [scene.spawn(shape, (first.x, first.y, _BASE[2] + (len(DISKS) - 1 - k) * _DISK_THICKNESS),
                             (0.0, 0.0, stand.yaw), RAVENS_COLORS[color])
                 for k, (shape, color) in enumerate(zip(DISKS, DISK_COLORS, strict=True))]
        moves = hanoi_moves(len(disks), 0, 1, 2)
        return [PoseGoal([disks[disk]], [self.rods[rod]], reward=1 / len(moves), symmetry=0.0) for disk, rod in moves]

    def pick_cells(self, bench: Workbench, obj: SceneObject) -> np.ndarray:
        """The disk's visible top at least ``_CUP_CLEARANCE`` from every rod and from the disk's centre."""
        cells = visible_cells(bench, obj)
        xs, ys = bench.grid.cell_center(cells[:, 0], cells[:, 1])
        centre = planar_pose(bench, obj)
        keep = np.hypot(xs - centre.x, ys - centre.y) >= _CUP_CLEARANCE
        for rod in self.rods:
            keep &= np.hypot(xs - rod.x, ys - rod.y) >= _CUP_CLEARANCE
        return cells[keep]
