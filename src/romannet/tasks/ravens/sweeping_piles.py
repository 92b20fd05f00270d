"""sweeping-piles: a pile of 50 cubes of 1 cm and a 0.12 x 0.12 m square zone marked on the table; sweep the
cubes into the zone with the spatula (a flat blade that only pushes: no suction here).

Spawn: the zone (drawn on the table, it collides with nothing) at a random free pose; the pile on 50 of the 64
cells of an 8 x 8 grid of 1.5 cm (0.115 m across; cells farther apart than a cube's diagonal, so no two cubes
touch at any yaw), each cube at a random yaw, the pile's centre at a random free pose within 0.25 m of the zone's
centre (so that sweeps of 0.10 m can bring it in) and clear of the zone (no credit at the start).

Credit: the fraction of the cubes' volume inside the zone (a zone goal); 20 pushes at most.

Oracle: sweep the cube farthest from the zone's centre towards it, on the action grid's rotation nearest that
direction, on a line through the zone's centre (shifted sideways as far as it takes for the cube to meet the
middle 6 cm of the blade). The blade comes down 1.7 cm behind the cube and slides its 0.10 m, but never beyond
2 cm into the zone (it then starts farther back): what it sweeps stops just inside the zone's edge, and the
cubes already in the zone are left where they are.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from romannet.sim.config import RAVENS_WORKBENCH, SUCTION_CUP_RADIUS
from romannet.sim.shapes import box_shape
from romannet.sim.workbench import PUSH_LENGTH, Workbench
from romannet.tasks.base import Snap, WorldAction
from romannet.tasks.ravens.base import (
    RAVENS_COLORS,
    Goal,
    NoRoom,
    RavensTask,
    Target,
    ZoneGoal,
    footprint_radius,
    planar_pose,
)

#: Ravens's small block: a 1 cm cube.
SMALL_BLOCK = box_shape("small-block", 0.01, 0.01, 0.01)
ZONE_SIZE = 0.12  # m a side
#: The zone, a flat square drawn on the table.
ZONE = box_shape("zone", ZONE_SIZE, ZONE_SIZE, 0.001)
CUBES = 50
_GRID = 8  # cells a side of the pile's grid
_PITCH = 0.015  # m between cells: more than a cube's diagonal (0.0141 m)
_JITTER = 0.0004  # m: each cube off its cell's centre at most this, so cubes stay apart
_PILE_REACH = 0.25  # m: the pile's centre lies this close to the zone's centre at most
_BEHIND = 0.017  # m behind the cube's centre the blade comes down: its half diagonal, half the blade, 8 mm clear
_INTO = 0.02  # m into the zone a sweep may end
_AIM = 0.03  # m: the swept cube meets the blade within this of the blade's middle


class SweepingPiles(RavensTask):
    """A pile of small cubes swept into a square zone with a spatula."""

    name = "sweeping-piles"
    primitives = ("push",)
    #: No suction here: the suction tip setting stays the default, so that it neither reads as this task's nor
    #: sets its recordings apart from those made before the Ravens workbench took Ravens's tip.
    default_workbench = replace(RAVENS_WORKBENCH, gripper="spatula", suction_tip_radius=SUCTION_CUP_RADIUS)
    max_steps = 20

    def __init__(self) -> None:
        super().__init__()
        self.zone = Target(0.0, 0.0)

    def build(self, bench: Workbench) -> list[Goal]:
        marker = self.add_fixture(bench, ZONE, RAVENS_COLORS["green"], collides=False)
        if marker is None:
            raise NoRoom(f"{self.name}: no room for the zone")
        self.zone = planar_pose(bench, marker)
        half = (_GRID - 1) * _PITCH / 2
        pile = self.free_pose(bench, math.hypot(half, half) + footprint_radius(SMALL_BLOCK),
                              near=(self.zone.x, self.zone.y, _PILE_REACH))
        if pile is None:
            raise NoRoom(f"{self.name}: no room for the pile near the zone")
        rng = bench.rng
        cubes = []
        for cell in rng.choice(_GRID * _GRID, CUBES, replace=False):
            i, j = divmod(int(cell), _GRID)
            dx, dy = rng.uniform(-_JITTER, _JITTER, 2)
            where = pile.compose(i * _PITCH - half + dx, j * _PITCH - half + dy)
            yaw = float(rng.uniform(0.0, math.pi / 2))
            cubes.append(bench.scene.spawn(SMALL_BLOCK, (where.x, where.y, 0.0), (0.0, 0.0, yaw),
                                           RAVENS_COLORS["brown"]))
        return [ZoneGoal(cubes, [self.zone], reward=1.0, symmetry=0.0, zone=self.zone, size=(ZONE_SIZE, ZONE_SIZE))]

    @property
    def ideal_actions(self) -> int:
        """No shorter bound is known than the step limit: every push may be needed."""
        return self.max_steps

    def out_of_steps(self, steps: int, picks: int, holding: bool) -> bool:
        """The ``max_steps``-th push is over (a push is one step)."""
        return steps >= self.max_steps

    def oracle(self, bench: Workbench, snap: Snap) -> WorldAction:
        centre = np.array([self.zone.x, self.zone.y])
        cubes = np.array([bench.scene.pose(cube)[0][:2] for cube in self.goals[0].objects])
        farthest = cubes[int(np.argmax(np.linalg.norm(cubes - centre, axis=1)))]
        towards = centre - farthest
        theta = snap(WorldAction("push", *farthest, math.atan2(towards[1], towards[0]) % (2 * math.pi))).theta
        along, across = np.array([math.cos(theta), math.sin(theta)]), np.array([-math.sin(theta), math.cos(theta)])
        lateral = float((farthest - centre) @ across)
        line = centre + across * (lateral - float(np.clip(lateral, -_AIM, _AIM)))  # the blade's middle passes here
        behind = float(towards @ along) + _BEHIND  # from the blade's start to the centre, along the sweep
        overshoot = PUSH_LENGTH - self._entry(line - along * behind, theta) - _INTO  # how far it would go too far
        start = line - along * (behind + max(overshoot, 0.0))
        return snap(WorldAction("push", float(start[0]), float(start[1]), theta))

    def _entry(self, point: np.ndarray, theta: float) -> float:
        """How far (m) from ``point`` along theta a line enters the zone (0 if inside, inf if it misses)."""
        c, s = math.cos(self.zone.yaw), math.sin(self.zone.yaw)
        offset = point - np.array([self.zone.x, self.zone.y])
        local = np.array([c * offset[0] + s * offset[1], -s * offset[0] + c * offset[1]])
        way = np.array([math.cos(theta - self.zone.yaw), math.sin(theta - self.zone.yaw)])
        near, far = 0.0, math.inf
        for axis in range(2):  # the slab method: the stretch of the line inside both pairs of sides
            if abs(way[axis]) < 1e-9:
                if abs(local[axis]) > ZONE_SIZE / 2:
                    return math.inf
                continue
            ends = sorted((sign * ZONE_SIZE / 2 - local[axis]) / way[axis] for sign in (-1, 1))
            near, far = max(near, ends[0]), min(far, ends[1])
        return near if near <= far else math.inf
