"""The 8 block shapes of VPG, built procedurally with true collision geometry, and the colour palette.

Canonical resting pose (rpy = 0), z up, sizes x, y, z in metres:

========== ======================= ==========================================================================
name        size                   canonical pose
========== ======================= ==========================================================================
triangle    0.093 x 0.05 x 0.049   triangular cross-section in the x-z plane, extruded along y, on its base
arch        0.10 x 0.05 x 0.05     on its two legs; the opening (0.05 wide, 0.03 high) runs along y
half-cube   0.05 x 0.05 x 0.025    box
plank       0.10 x 0.05 x 0.025    box
cube        0.05 x 0.05 x 0.05     box
long-block  0.05 x 0.05 x 0.10     box standing on its end
half-cyl.   0.05 x 0.05 x 0.025    flat face down, axis along x
cylinder    0.045 diam. x 0.05     upright
========== ======================= ==========================================================================

Every body's origin is the centre of its axis-aligned bounding box in the canonical pose. Collision geometry is
exact where PyBullet has the primitive (box, cylinder); the prism and the half-cylinder are convex hulls of their
true vertices (the half-cylinder's arc with 24 segments); the arch is a compound of three boxes, so its opening is
really open.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.spatial import ConvexHull

# Ten colours (RGB in [0, 1]), named in COLORS.
PALETTE: tuple[tuple[float, float, float], ...] = (
    (0.31, 0.47, 0.65),
    (0.35, 0.63, 0.31),
    (0.61, 0.46, 0.37),
    (0.95, 0.56, 0.17),
    (0.93, 0.79, 0.28),
    (0.73, 0.69, 0.67),
    (0.88, 0.34, 0.35),
    (0.69, 0.48, 0.63),
    (0.46, 0.72, 0.70),
    (1.00, 0.62, 0.66),
)

#: The palette by name.
COLORS: dict[str, tuple[float, float, float]] = dict(
    zip(("blue", "green", "brown", "orange", "yellow", "grey", "red", "purple", "cyan", "pink"), PALETTE, strict=True)
)

#: Density of the blocks (kg / m^3): wooden toy blocks.
BLOCK_DENSITY = 600.0

_ARC_SEGMENTS = 24
_ARCH_LEG = 0.025  # leg width along x (m); the opening between the legs is 0.10 - 2 * 0.025 = 0.05 m
_ARCH_TOP = 0.02  # thickness of the lintel (m); the opening is 0.05 - 0.02 = 0.03 m high


@dataclass(frozen=True)
class Part:
    """One convex piece of a shape: a box, a cylinder (axis z) or a convex mesh, offset from the body origin."""

    kind: str  # "box" | "cylinder" | "mesh"
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: Turn (rad) about z of a box part in a compound of boxes (a bowl's wall segments).
    yaw: float = 0.0
    half_extents: tuple[float, float, float] = (0.0, 0.0, 0.0)  # box
    radius: float = 0.0  # cylinder
    length: float = 0.0  # cylinder
    vertices: tuple[tuple[float, float, float], ...] = ()  # mesh (convex hull of these)

    def corner_points(self) -> np.ndarray:
        """Points whose convex hull is this part, in the body frame, (N, 3) metres."""
        if self.kind == "box":
            signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
            points = signs * np.array(self.half_extents)
        elif self.kind == "cylinder":
            angles = np.linspace(0.0, 2 * np.pi, 48, endpoint=False)
            ring = np.stack([self.radius * np.cos(angles), self.radius * np.sin(angles)], axis=1)
            points = np.concatenate(
                [np.c_[ring, np.full(48, -self.length / 2)], np.c_[ring, np.full(48, self.length / 2)]]
            )
        else:
            points = np.array(self.vertices, float)
        if self.yaw:
            c, s = np.cos(self.yaw), np.sin(self.yaw)
            points = points @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        return points + np.array(self.offset)


@dataclass(frozen=True)
class Shape:
    """A block shape: its name, canonical size (x, y, z) in metres and its convex parts."""

    name: str
    size: tuple[float, float, float]
    parts: tuple[Part, ...]
    #: Drawn as a ball of this radius (m) about the origin instead of its parts, which still collide (Ravens's
    #: rope beads: a box to collide, a ball to see); 0: drawn as its parts.
    ball_radius: float = 0.0

    @cached_property
    def points(self) -> np.ndarray:
        """Hull points of all parts in the body frame, (N, 3) metres; used for extents under any rotation."""
        return np.concatenate([part.corner_points() for part in self.parts])

    @cached_property
    def volume(self) -> float:
        """Volume in m^3 (parts do not overlap)."""
        total = 0.0
        for part in self.parts:
            if part.kind == "box":
                total += float(np.prod(2 * np.array(part.half_extents)))
            elif part.kind == "cylinder":
                total += float(np.pi * part.radius**2 * part.length)
            else:
                total += float(ConvexHull(np.array(part.vertices)).volume)
        return total

    @property
    def mass(self) -> float:
        """Mass in kg at BLOCK_DENSITY."""
        return self.volume * BLOCK_DENSITY


def box_shape(name: str, x: float, y: float, z: float) -> Shape:
    """A box of size x, y, z (m) called ``name``."""
    return Shape(name, (x, y, z), (Part("box", half_extents=(x / 2, y / 2, z / 2)),))


def _triangle_prism() -> Shape:
    x, y, z = 0.093, 0.05, 0.049
    section = [(-x / 2, -z / 2), (x / 2, -z / 2), (0.0, z / 2)]  # (x, z) of the triangle, base down
    vertices = tuple((px, sy * y / 2, pz) for px, pz in section for sy in (-1, 1))
    return Shape("triangle", (x, y, z), (Part("mesh", vertices=vertices),))


def _half_cylinder() -> Shape:
    length, radius = 0.05, 0.025
    angles = np.linspace(0.0, np.pi, _ARC_SEGMENTS + 1)
    # Arc in the y-z plane, flat face on z = -radius / 2 (the AABB centre is the origin).
    arc = [(radius * np.cos(a), radius * np.sin(a) - radius / 2) for a in angles]
    vertices = tuple((sx * length / 2, float(py), float(pz)) for py, pz in arc for sx in (-1, 1))
    return Shape("half-cylinder", (length, 2 * radius, radius), (Part("mesh", vertices=vertices),))


def _arch() -> Shape:
    x, y, z = 0.10, 0.05, 0.05
    leg = Part("box", half_extents=(_ARCH_LEG / 2, y / 2, (z - _ARCH_TOP) / 2))
    leg_z = -z / 2 + (z - _ARCH_TOP) / 2
    legs = [
        Part("box", offset=(sx * (x / 2 - _ARCH_LEG / 2), 0.0, leg_z), half_extents=leg.half_extents)
        for sx in (-1, 1)
    ]
    lintel = Part("box", offset=(0.0, 0.0, z / 2 - _ARCH_TOP / 2), half_extents=(x / 2, y / 2, _ARCH_TOP / 2))
    return Shape("arch", (x, y, z), (*legs, lintel))


def _cylinder() -> Shape:
    return Shape("cylinder", (0.045, 0.045, 0.05), (Part("cylinder", radius=0.0225, length=0.05),))


SHAPES: dict[str, Shape] = {
    shape.name: shape
    for shape in (
        _triangle_prism(),
        _arch(),
        box_shape("half-cube", 0.05, 0.05, 0.025),
        box_shape("plank", 0.10, 0.05, 0.025),
        box_shape("cube", 0.05, 0.05, 0.05),
        box_shape("long-block", 0.05, 0.05, 0.10),
        _half_cylinder(),
        _cylinder(),
    )
}
SHAPE_NAMES: tuple[str, ...] = tuple(SHAPES)


def flat_shaded_mesh(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Triangles of the convex hull of ``vertices``, outward-wound, one vertex per corner for flat shading.

    Returns (positions (3T, 3), normals (3T, 3), indices (3T,)) for a PyBullet visual mesh.
    """
    hull = ConvexHull(vertices)
    positions, normals = [], []
    for simplex, equation in zip(hull.simplices, hull.equations, strict=True):
        tri = vertices[simplex]
        normal = equation[:3]
        if np.dot(np.cross(tri[1] - tri[0], tri[2] - tri[0]), normal) < 0:
            tri = tri[[0, 2, 1]]
        positions.append(tri)
        normals.append(np.repeat(normal[None], 3, axis=0))
    positions_arr = np.concatenate(positions)
    return positions_arr, np.concatenate(normals), np.arange(len(positions_arr))
