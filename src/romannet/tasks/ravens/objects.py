"""Objects several Ravens tasks use, built from boxes (no asset files). Sizes in metres, origin at the centre of
the axis-aligned bounding box, z up."""

from __future__ import annotations

import math

from romannet.sim.shapes import Part, Shape, box_shape

#: Ravens's block: a 4 cm cube.
BLOCK = box_shape("block", 0.04, 0.04, 0.04)

_BOWL_SEGMENTS = 12
_BOWL_INNER = 0.05  # m from the centre to the inside of the wall (across flats)
_BOWL_WALL = 0.008  # m thick
_BOWL_HEIGHT = 0.025  # m


def ring_shape(name: str, inner: float, wall: float, height: float, segments: int = 12) -> Shape:
    """A ring about the z axis called ``name``: ``segments`` box segments ``wall`` thick (m) whose inside is
    ``inner`` (m) from the centre (across flats), ``height`` tall; 2 (inner + wall) across its outside's flats."""
    apothem = inner + wall / 2
    side = 2 * (inner + wall) * math.tan(math.pi / segments)  # the outer side: no gaps
    parts = tuple(
        Part("box", offset=(apothem * math.cos(angle), apothem * math.sin(angle), 0.0), yaw=angle,
             half_extents=(wall / 2, side / 2, height / 2))
        for angle in (2 * math.pi * k / segments for k in range(segments))
    )
    size = 2 * (inner + wall)
    return Shape(name, (size, size, height), parts)


#: A bowl 0.116 m across: a ring of 12 wall segments on the table, open at the bottom (the table is its floor),
#: so that a block inside rests on the table within 0.05 m of the centre.
BOWL = ring_shape("bowl", _BOWL_INNER, _BOWL_WALL, _BOWL_HEIGHT, _BOWL_SEGMENTS)
