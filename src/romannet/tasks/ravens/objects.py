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


def _bowl() -> Shape:
    """A bowl 0.116 m across: a ring of 12 wall segments on the table, open at the bottom (the table is its
    floor), so that a block inside rests on the table within 0.05 m of the centre."""
    apothem = _BOWL_INNER + _BOWL_WALL / 2
    side = 2 * (_BOWL_INNER + _BOWL_WALL) * math.tan(math.pi / _BOWL_SEGMENTS)  # the outer side: no gaps
    parts = tuple(
        Part("box", offset=(apothem * math.cos(angle), apothem * math.sin(angle), 0.0), yaw=angle,
             half_extents=(_BOWL_WALL / 2, side / 2, _BOWL_HEIGHT / 2))
        for angle in (2 * math.pi * k / _BOWL_SEGMENTS for k in range(_BOWL_SEGMENTS))
    )
    size = 2 * (_BOWL_INNER + _BOWL_WALL)
    return Shape("bowl", (size, size, _BOWL_HEIGHT), parts)


BOWL = _bowl()
