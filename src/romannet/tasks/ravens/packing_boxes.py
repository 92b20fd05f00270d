"""packing-boxes: a container (a brown fixture, as Ravens's container-template.urdf: walls 2 mm thick and 5 cm tall
round an inside 0.05-0.3 m a side, on a floor 2 mm thick) and the boxes cut from its inside by Ravens's k-d split,
scattered on the table; pack them all back into the container.

The split (Ravens's): the inside less 1 cm a side is cut again and again, each piece across a random side longer
than 0.1 m at a uniform point at least 0.05 m from its ends, until no side is that long; the pieces keep 1 cm
between them and become boxes 0.05 m tall (1 to about 17 of them). Each box starts turned from its place in the
container by a multiple of 20 degrees: turns that 18 and 36 rotations both make exactly, since a box fits its
place with 5 mm to spare a side, and a 0.1 m box turned 10 degrees off widens by 7.9 mm a side.

Credit: the fraction of the boxes' volume (their sample points) inside the container (Ravens's zone goal). 20
pick-and-place pairs at most.
"""

from __future__ import annotations

import math

import numpy as np

from romannet.sim.shapes import Part, Shape, box_shape
from romannet.sim.workbench import Workbench
from romannet.tasks.ravens.base import RAVENS_COLORS, Goal, NoRoom, RavensTask, ZoneGoal

INSIDE = (0.05, 0.3)  # m: the container's inside, each side drawn uniformly in this range
_WALL = 0.002  # m thick, the walls' and the floor's (Ravens's container-template.urdf)
_WALL_HEIGHT = 0.05  # m (Ravens's: the zone's height)
_MARGIN = 0.01  # m between the boxes, and between the boxes and the walls
_MIN_SIDE = 0.05  # m: a cut leaves at least this on each side of it
_BOX_HEIGHT = 0.05  # m
_TURN = math.radians(20)  # the boxes start turned from their places by a multiple of this
_BOX_COLORS = tuple(name for name in RAVENS_COLORS if name != "brown")  # Ravens's: all but the container's


def container(x: float, y: float) -> Shape:
    """Four walls round an inside ``x`` by ``y`` (m) on a floor, the origin at the inside's centre."""
    half_height = _WALL_HEIGHT / 2
    floor = Part("box", offset=(0.0, 0.0, (_WALL - _WALL_HEIGHT) / 2), half_extents=(x / 2, y / 2, _WALL / 2))
    walls = [Part("box", offset=(0.0, sy * (y + _WALL) / 2, 0.0), half_extents=(x / 2 + _WALL, _WALL / 2, half_height))
             for sy in (-1, 1)]
    walls += [Part("box", offset=(sx * (x + _WALL) / 2, 0.0, 0.0), half_extents=(_WALL / 2, y / 2, half_height))
              for sx in (-1, 1)]
    return Shape("container", (x + 2 * _WALL, y + 2 * _WALL, _WALL_HEIGHT), (floor, *walls))


def kd_split(size: tuple[float, float], rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray]]:
    """The pieces of an inside of ``size`` (m) by Ravens's k-d split: (centre (2,), size (2,)) each, metres,
    in the inside's frame."""
    pieces, todo = [], [(np.zeros(2), np.array(size, float) - 2 * _MARGIN)]
    while todo:
        centre, side = todo.pop()
        long_sides = np.flatnonzero(side > 2 * _MIN_SIDE)
        if not len(long_sides):
            pieces.append((centre, side))
            continue
        axis = int(rng.choice(long_sides))
        cut = float(rng.uniform(_MIN_SIDE, side[axis] - _MIN_SIDE))  # from the piece's low end
        low = centre[axis] - side[axis] / 2
        for start, end in ((low, low + cut - _MARGIN / 2), (low + cut + _MARGIN / 2, low + side[axis])):
            child_centre, child_side = centre.copy(), side.copy()
            child_centre[axis], child_side[axis] = (start + end) / 2, end - start
            todo.append((child_centre, child_side))
    return pieces


class PackingBoxes(RavensTask):
    """The boxes cut from a container's inside, packed back into it."""

    name = "packing-boxes"
    max_steps = 20
    revision = 2  # 2: Ravens's container (thin walls 5 cm tall, a floor), box colours and red; the oracle's
    # lesser turn

    def build(self, bench: Workbench) -> list[Goal]:
        rng = bench.rng
        inside = (float(rng.uniform(*INSIDE)), float(rng.uniform(*INSIDE)))
        shape = container(*inside)
        where = self.free_pose(bench, math.hypot(*shape.size[:2]) / 2)
        if where is None:
            raise NoRoom(f"{self.name}: no room for the container")
        bench.scene.add_fixture(shape, (where.x, where.y, 0.0), (0.0, 0.0, where.yaw), RAVENS_COLORS["brown"])
        pieces = sorted(kd_split(inside, rng), key=lambda piece: -float(np.prod(piece[1])))  # largest first
        boxes, slots = [], []
        for k, (centre, side) in enumerate(pieces):
            start = self.free_pose(bench, math.hypot(*side) / 2)
            if start is None:
                raise NoRoom(f"{self.name}: no room for {len(pieces)} boxes")
            slot = where.compose(float(centre[0]), float(centre[1]))
            yaw = slot.yaw + _TURN * int(rng.integers(round(2 * math.pi / _TURN)))
            color = RAVENS_COLORS[_BOX_COLORS[int(rng.integers(len(_BOX_COLORS)))]]
            box = box_shape(f"box-{k}", float(side[0]), float(side[1]), _BOX_HEIGHT)
            boxes.append(bench.scene.spawn(box, (start.x, start.y, 0.0), (0.0, 0.0, yaw), color))
            slots.append(slot)
        return [ZoneGoal(boxes, slots, reward=1.0, allowed=np.eye(len(boxes), dtype=bool), symmetry=math.pi,
                         zone=where, size=inside)]
