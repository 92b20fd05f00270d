"""manipulating-rope: a rope of 20 beads lies on the table beside a three-sided square outline drawn on it; lay
the rope along the square's missing side, from one corner to the other.

Sizes (Ravens's): the beads are 1 cm cubes (drawn as balls 1.5 cm across), each joined to the next by a
point-to-point constraint half way between them; the square's side is 2 x 0.005 x 20 x sqrt(2) = 0.283 m and the
beads lie a twentieth of it, 0.0141 m, apart, so that the straight rope spans the open side; a bead's place is the
middle of its twentieth of that side. The suction cup drags the rope by the bead it holds (see
:mod:`romannet.sim.workbench`).

Colours (Ravens's): the beads red but the two ends, which stay white (PyBullet's default colour, left unchanged
in Ravens) and so show where the rope ends; the oracle always moves an end bead.

Spawn: the square (drawn only: it collides with nothing) at a random free pose; the rope laid on the table as an
arc bent by 180 to 270 degrees either way, at a random free pose clear of the square by more than the tolerance
(no credit at the start).

Credit: 1/20 per bead within 0.02 m of its place (Ravens's tolerance for this task), the rope either way round
(bead i at place i or at place 19 - i), one bead a place; 20 pick-and-place pairs at most.

Oracle: the rope taken the way round whose places are nearer its beads in all. First a tow: an end bead is
carried to 0.03 m past the far end of the side (where the other end bead belongs; of the two ends, the one
nearer its such point inside the workspace), the rope following, then back along the side onto its own place,
which lays the rest of the rope along the side behind it. Then, while beads are off, the end bead lying farther
short of its place (towards the side's middle) is pulled out along the side to 0.005 m past its place: that
draws the rope straight, or slides it along the side where it lies shifted (pulling the other end would push the
rope and buckle it).
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np

from romannet.sim.shapes import Part, Shape, box_shape
from romannet.sim.workbench import Workbench
from romannet.tasks.base import Snap, WorldAction
from romannet.tasks.ravens.base import (
    RAVENS_COLORS,
    RAVENS_GREEN,
    Goal,
    NoRoom,
    PoseGoal,
    RavensTask,
    Target,
    footprint_radius,
    planar_pose,
)

BEADS = 20
#: A 1 cm cube to collide, drawn as a ball 1.5 cm across (Ravens's beads).
BEAD = dataclasses.replace(box_shape("bead", 0.01, 0.01, 0.01), ball_radius=0.0075)
END_BEAD_COLOR = (1.0, 1.0, 1.0)  # the two ends' (white); the others are red
SIDE = 2 * 0.005 * BEADS * math.sqrt(2)  # m: the square's side
SPACING = SIDE / BEADS  # m between neighbouring beads' centres
TOLERANCE = 0.02  # m
_LINE = 0.01  # m: the width of the outline's lines (Ravens's)
_LINE_THICKNESS = 0.001  # m
_JOINT_FORCE = 100.0  # N at most in a joint (Ravens's)
_STRETCH = 0.005  # m past its place the oracle pulls an end bead, out along the side, to draw the rope taut
_STAGE = 0.03  # m past the side's far end the oracle brings the rope's head before towing it along the side
_BEND = (math.pi, 1.5 * math.pi)  # rad: the spawned arc's bend, end to end, drawn in this range either way


def square_outline() -> Shape:
    """The square's three lines, the open side along +y: (-x, +x and -y sides), just outside the square."""
    half, line = SIDE / 2, _LINE / 2
    sides = ((-half - line, 0.0, line, half + _LINE), (half + line, 0.0, line, half + _LINE),
             (0.0, -half - line, half + _LINE, line))
    parts = tuple(Part("box", offset=(x, y, 0.0), half_extents=(hx, hy, _LINE_THICKNESS / 2)) for x, y, hx, hy in sides)
    return Shape("square-outline", (SIDE + 2 * _LINE, SIDE + _LINE, _LINE_THICKNESS), parts)


SQUARE = square_outline()


def rope_points(bend: float) -> np.ndarray:
    """The beads' centres (BEADS, 2) in metres on an arc bent by ``bend`` radians end to end, about their mean."""
    headings = bend * (np.arange(BEADS - 1) / (BEADS - 2) - 0.5)
    steps = SPACING * np.stack([np.cos(headings), np.sin(headings)], axis=1)
    points = np.concatenate([np.zeros((1, 2)), np.cumsum(steps, axis=0)])
    return points - points.mean(axis=0)


class ManipulatingRope(RavensTask):
    """A rope of beads laid along the open side of a square."""

    name = "manipulating-rope"
    max_steps = 20
    revision = 4  # 2: Ravens's colours, white ends on a red rope; 3: Ravens's outline, pure green and 10 mm wide;
    # 4: Ravens's red, beads drawn as Ravens's balls

    def build(self, bench: Workbench) -> list[Goal]:
        self._tow: tuple[np.ndarray, int, list[np.ndarray]] | None = None  # the oracle's plan, once an episode
        self._stage = 0  # the head's stops reached
        rng = bench.rng
        marker = self.add_fixture(bench, SQUARE, RAVENS_GREEN, collides=False)
        if marker is None:
            raise NoRoom(f"{self.name}: no room for the square")
        square = planar_pose(bench, marker)
        places = [square.compose(SIDE / 2 - (k + 0.5) * SPACING, SIDE / 2) for k in range(BEADS)]
        points = rope_points(float(rng.uniform(*_BEND)) * (1 if rng.random() < 0.5 else -1))
        radius = float(np.linalg.norm(points, axis=1).max()) + footprint_radius(BEAD) + TOLERANCE
        pose = self.free_pose(bench, radius)
        if pose is None:
            raise NoRoom(f"{self.name}: no room for the rope")
        beads = []
        for k, (x, y) in enumerate(points):
            where = pose.compose(float(x), float(y))
            color = END_BEAD_COLOR if k in (0, BEADS - 1) else RAVENS_COLORS["red"]
            beads.append(bench.scene.spawn(BEAD, (where.x, where.y, 0.0), (0.0, 0.0, pose.yaw), color))
        for a, b in itertools.pairwise(beads):
            middle = (bench.scene.pose(a)[0] + bench.scene.pose(b)[0]) / 2
            bench.scene.join(a, b, tuple(float(v) for v in middle), _JOINT_FORCE)
        either_way = np.eye(BEADS, dtype=bool) | np.eye(BEADS, dtype=bool)[::-1]
        return [PoseGoal(beads, places, reward=1.0, allowed=either_way, symmetry=0.0, tolerance=TOLERANCE)]

    def oracle(self, bench: Workbench, snap: Snap) -> WorldAction:
        goal = self.goals[0]
        beads = np.array([bench.scene.pose(bead)[0][:2] for bead in goal.objects])
        if self._tow is None:
            self._tow = self._plan_tow(bench, beads)
        way, head, stops = self._tow
        towing = self._stage < len(stops)
        held = bench.held_object()
        if held is not None:
            if towing:
                x, y = stops[self._stage]
                self._stage += 1
            else:
                end = goal.objects.index(held)
                outward = (way[end] - way.mean(axis=0)) / np.linalg.norm(way[end] - way.mean(axis=0))
                x, y = way[end] + outward * _STRETCH
            return self.place_action(bench, Target(float(x), float(y)), 0.0, snap)
        x, y = beads[head if towing else self._slackest_end(beads, way)]
        return snap(WorldAction("pick", float(x), float(y), 0.0))

    @staticmethod
    def _slackest_end(beads: np.ndarray, way: np.ndarray) -> int:
        """The end bead (0 or BEADS - 1) lying farther short of its place (along the side, towards its middle):
        pulling it out straightens the rope, where pulling the other end would push the rope."""
        middle = way.mean(axis=0)
        shortfall = []
        for end in (0, BEADS - 1):
            outward = (way[end] - middle) / np.linalg.norm(way[end] - middle)
            shortfall.append(float((way[end] - beads[end]) @ outward))
        return 0 if shortfall[0] >= shortfall[1] else BEADS - 1

    def _plan_tow(self, bench: Workbench, beads: np.ndarray) -> tuple[np.ndarray, int, list[np.ndarray]]:
        """The oracle's plan for the episode: the places bead by bead (the way round nearer the beads in all),
        the head bead and where it is towed (just past the side's far end, then its own place)."""
        places = np.array([(target.x, target.y) for target in self.goals[0].targets])
        way = min((places, places[::-1]), key=lambda way: float(np.linalg.norm(beads - way, axis=1).sum()))
        along = (way[-1] - way[0]) / np.linalg.norm(way[-1] - way[0])
        tows = [(0, [way[-1] + along * _STAGE, way[0]]), (BEADS - 1, [way[0] - along * _STAGE, way[-1]])]
        inside = [tow for tow in tows if bench.config.workspace.contains(*tow[1][0], margin=0.01)]
        head, stops = min(inside or tows, key=lambda tow: float(np.linalg.norm(beads[tow[0]] - tow[1][0])))
        return way, head, stops
