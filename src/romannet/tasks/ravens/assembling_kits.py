"""assembling-kits: a kit board (0.28 x 0.2 m, a fixture) with 5 slots drawn on it, and 5 flat shapes (about
0.06 m wide, 0.02 m thick) on the table; put each shape on a slot of its kind, in the slot's pose.

The shapes are 5 draws (repeats allowed, as in Ravens) of 20 kinds of our own design: 14 for training episodes
and 6 seen only in test episodes (``mode="test"``, see :meth:`romannet.tasks.base.Task.set_mode`): convex
polygons, a disc, and letters and frames built from boxes. Each slot is its shape's outline, drawn 2 mm thick
and not colliding (Ravens's kit has holes; a drawn outline keeps the board one box), at Ravens's 5 places on the
board and a random yaw.

Credit: 1/5 per shape within 0.01 m of a slot of its kind and within 15 degrees of its yaw modulo the shape's
symmetry (the turn that leaves it looking the same: a square's quarter turn, 0 for the disc). 10
pick-and-place pairs at most.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet

from romannet.sim.shapes import Part, Shape
from romannet.sim.workbench import Workbench
from romannet.tasks.ravens.base import RAVENS_COLORS, Goal, NoRoom, PoseGoal, RavensTask, planar_pose

THICKNESS = 0.02  # m: the shapes
BOARD_SIZE = (0.28, 0.2)  # m
_BOARD_HEIGHT = 0.005  # m
_SLOT_THICKNESS = 0.002  # m: the drawn outlines
#: Ravens's slots on the board (m, the board's frame): 3 along the back row, 2 along the front.
SLOTS = ((-0.09, 0.045), (0.0, 0.045), (0.09, 0.045), (-0.045, -0.045), (0.045, -0.045))
_SHAPE_COLORS = ("purple", "blue", "green", "yellow", "red")
_BOARD_COLOR = RAVENS_COLORS["brown"]  # Ravens's kit.urdf
_SLOT_COLOR = (0.25, 0.25, 0.25)
_STROKE = 0.016  # m: the width of the letters' and frames' strokes
_W = _STROKE


@dataclass(frozen=True)
class KitShape:
    """One kind of kit shape, seen from above (m): ``boxes`` (x0, y0, x1, y1) rectangles that touch but do not
    overlap, or one convex ``polygon``, or a disc of ``radius``; ``symmetry`` its yaw symmetry (rad)."""

    name: str
    symmetry: float
    boxes: tuple[tuple[float, float, float, float], ...] = ()
    polygon: tuple[tuple[float, float], ...] = ()
    radius: float = 0.0

    def shape(self, thickness: float, suffix: str = "") -> Shape:
        """The shape ``thickness`` (m) thick, its origin at its centre of symmetry (a polygon's: the mean of its
        corners; the boxes': the centre of their bounding box), about which ``symmetry`` turns it onto itself."""
        if self.radius:
            return Shape(self.name + suffix, (2 * self.radius, 2 * self.radius, thickness),
                         (Part("cylinder", radius=self.radius, length=thickness),))
        outline = np.array(self.polygon if self.polygon else [corner for x0, y0, x1, y1 in self.boxes
                                                               for corner in ((x0, y0), (x1, y1))])
        low, high = outline.min(axis=0), outline.max(axis=0)
        centre, size = outline.mean(axis=0) if self.polygon else (low + high) / 2, (*(high - low), thickness)
        if self.polygon:
            vertices = tuple((float(x), float(y), z) for x, y in outline - centre
                             for z in (-thickness / 2, thickness / 2))
            return Shape(self.name + suffix, size, (Part("mesh", vertices=vertices),))
        parts = tuple(Part("box", offset=((x0 + x1) / 2 - centre[0], (y0 + y1) / 2 - centre[1], 0.0),
                           half_extents=((x1 - x0) / 2, (y1 - y0) / 2, thickness / 2)) for x0, y0, x1, y1 in self.boxes)
        return Shape(self.name + suffix, size, parts)


def _regular(sides: int, radius: float) -> tuple[tuple[float, float], ...]:
    """A regular polygon of ``sides`` with its corners ``radius`` (m) from the centre, a side at the bottom."""
    angles = -math.pi / 2 + math.pi / sides + 2 * math.pi * np.arange(sides) / sides
    return tuple((float(radius * math.cos(a)), float(radius * math.sin(a))) for a in angles)


_HALF_DISC = tuple((0.032 * math.cos(a), 0.032 * math.sin(a)) for a in np.linspace(0.0, math.pi, 13))
#: The 20 kinds: the first 14 for training episodes, the last 6 for test episodes only.
KIT_SHAPES: tuple[KitShape, ...] = (
    KitShape("square", math.pi / 2, boxes=((-0.025, -0.025, 0.025, 0.025),)),
    KitShape("disc", 0.0, radius=0.03),
    KitShape("triangle", 2 * math.pi / 3, polygon=_regular(3, 0.035)),
    KitShape("pentagon", 2 * math.pi / 5, polygon=_regular(5, 0.032)),
    KitShape("hexagon", math.pi / 3, polygon=_regular(6, 0.031)),
    KitShape("rectangle", math.pi, boxes=((-0.032, -0.018, 0.032, 0.018),)),
    KitShape("plus", math.pi / 2, boxes=((-0.03, -_W / 2, 0.03, _W / 2), (-_W / 2, _W / 2, _W / 2, 0.03),
                                         (-_W / 2, -0.03, _W / 2, -_W / 2))),
    KitShape("ell", 2 * math.pi, boxes=((-0.022, -0.03, -0.022 + _W, 0.03), (-0.022 + _W, -0.03, 0.022, -0.03 + _W))),
    KitShape("tee", 2 * math.pi, boxes=((-0.03, 0.03 - _W, 0.03, 0.03), (-_W / 2, -0.03, _W / 2, 0.03 - _W))),
    KitShape("semicircle", 2 * math.pi, polygon=_HALF_DISC),
    KitShape("right-triangle", 2 * math.pi, polygon=((0.0, 0.0), (0.06, 0.0), (0.0, 0.045))),
    KitShape("aitch", math.pi, boxes=((-0.026, -0.03, -0.026 + _W, 0.03), (0.026 - _W, -0.03, 0.026, 0.03),
                                      (-0.026 + _W, -_W / 2, 0.026 - _W, _W / 2))),
    KitShape("parallelogram", math.pi, polygon=((-0.035, -0.02), (0.015, -0.02), (0.035, 0.02), (-0.015, 0.02))),
    KitShape("stairs", 2 * math.pi, boxes=((-0.03, -0.03, 0.03, -0.01), (-0.03, -0.01, 0.01, 0.01),
                                           (-0.03, 0.01, -0.01, 0.03))),
    KitShape("octagon", math.pi / 4, polygon=_regular(8, 0.031)),
    KitShape("rhombus", math.pi, polygon=((0.035, 0.0), (0.0, 0.022), (-0.035, 0.0), (0.0, -0.022))),
    KitShape("trapezoid", 2 * math.pi, polygon=((-0.035, -0.02), (0.035, -0.02), (0.018, 0.02), (-0.018, 0.02))),
    KitShape("zed", math.pi, boxes=((-0.03, 0.03 - _W, _W / 2, 0.03), (-_W / 2, -0.03 + _W, _W / 2, 0.03 - _W),
                                    (-_W / 2, -0.03, 0.03, -0.03 + _W))),
    KitShape("frame", math.pi / 2, boxes=((-0.028, 0.028 - _W, 0.028, 0.028), (-0.028, -0.028, 0.028, -0.028 + _W),
                                          (-0.028, -0.028 + _W, -0.028 + _W, 0.028 - _W),
                                          (0.028 - _W, -0.028 + _W, 0.028, 0.028 - _W))),
    KitShape("ee", 2 * math.pi, boxes=((-0.024, -0.03, -0.024 + _W, 0.03), (-0.024 + _W, 0.03 - _W, 0.022, 0.03),
                                       (-0.024 + _W, -_W / 2, 0.014, _W / 2), (-0.024 + _W, -0.03, 0.022, -0.03 + _W))),
)
TRAIN_SHAPES, TEST_SHAPES = KIT_SHAPES[:14], KIT_SHAPES[14:]
BOARD = Shape("kit", (*BOARD_SIZE, _BOARD_HEIGHT),
              (Part("box", half_extents=(BOARD_SIZE[0] / 2, BOARD_SIZE[1] / 2, _BOARD_HEIGHT / 2)),))


class AssemblingKits(RavensTask):
    """Five flat shapes onto their slots on a kit board."""

    name = "assembling-kits"
    max_steps = 10
    revision = 3  # 2: Ravens's brown board; 3: Ravens's red, the oracle's lesser turn

    def build(self, bench: Workbench) -> list[Goal]:
        rng = bench.rng
        pool = TRAIN_SHAPES if self.mode == "train" else TEST_SHAPES
        self.kinds = [pool[int(k)] for k in rng.integers(len(pool), size=len(SLOTS))]
        board = self.add_fixture(bench, BOARD, _BOARD_COLOR)
        if board is None:
            raise NoRoom(f"{self.name}: no room for the kit")
        kit = planar_pose(bench, board)
        client = bench.scene.client
        slots = []
        for kind, (x, y) in zip(self.kinds, SLOTS, strict=True):
            slot = kit.compose(x, y, float(rng.uniform(0.0, 2 * math.pi)))
            marker = bench.scene.add_fixture(kind.shape(_SLOT_THICKNESS, "-slot"), (slot.x, slot.y, _BOARD_HEIGHT),
                                             (0.0, 0.0, slot.yaw), _SLOT_COLOR)
            # Drawn only: a shape rests on the board whatever part of the outline it covers.
            pybullet.setCollisionFilterGroupMask(marker.body, -1, 0, 0, physicsClientId=client)
            slots.append(slot)
        pieces = [self.add_object(bench, kind.shape(THICKNESS), RAVENS_COLORS[color])
                  for kind, color in zip(self.kinds, _SHAPE_COLORS, strict=True)]
        if None in pieces:
            raise NoRoom(f"{self.name}: no room for the shapes")
        allowed = np.array([[a.name == b.name for b in self.kinds] for a in self.kinds])
        return [PoseGoal(pieces, slots, reward=1.0, allowed=allowed, symmetries=tuple(k.symmetry for k in self.kinds))]
