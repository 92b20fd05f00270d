"""Actions, in the two forms every layer uses, and the grid that turns one into the other.

- ``PixelAction(primitive, rotation, row, col)``: what the networks score and the environments take: the primitive
  at the centre of map cell [row, col] with the gripper at rotation index ``rotation`` of R. Its array form
  (``to_array``, ``np.asarray``) is Gymnasium's ``(primitive index, rotation, row, col)`` int64 vector, primitive
  indexing ``PRIMITIVES``.
- ``WorldAction(primitive, x, y, theta)``: the primitive at a world pose (metres, radians), as the workbench
  executes it and the oracles propose it.
- ``ActionGrid(rotations, grid, half_turn)``: the one place where a pixel action becomes a pose and back:
  theta = r * 2 pi / R counter-clockwise from +x (r * pi / R for the primitives of ``half_turn``), (x, y) the
  centre of cell [i, j] (see :class:`~romannet.sim.heightmap.MapGrid`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from romannet.errors import RomannetError
from romannet.sim import PRIMITIVES
from romannet.sim.heightmap import MapGrid


@dataclass(frozen=True)
class PixelAction:
    """A primitive at map cell [row, col] (rows along y, columns along x) with rotation index ``rotation``."""

    primitive: str
    rotation: int
    row: int
    col: int

    def __post_init__(self) -> None:
        if self.primitive not in PRIMITIVES:
            raise RomannetError(f"unknown primitive {self.primitive!r} (expected one of {', '.join(PRIMITIVES)})")
        for name in ("rotation", "row", "col"):
            object.__setattr__(self, name, int(getattr(self, name)))

    @classmethod
    def from_array(cls, action: Any) -> PixelAction:
        """The action of Gymnasium's form ``(primitive index, rotation, row, col)`` (any integer sequence)."""
        values = np.asarray(action).reshape(-1)
        if values.size != 4:
            raise RomannetError(f"an action is (primitive, rotation, row, column), got {values.size} values")
        primitive, rotation, row, col = (int(v) for v in values)
        if not 0 <= primitive < len(PRIMITIVES):
            raise RomannetError(f"primitive index {primitive} is not in 0..{len(PRIMITIVES) - 1} "
                                f"({', '.join(PRIMITIVES)})")
        return cls(PRIMITIVES[primitive], rotation, row, col)

    @classmethod
    def of(cls, action: PixelAction | Any) -> PixelAction:
        """``action`` itself, or the action of its array form."""
        return action if isinstance(action, PixelAction) else cls.from_array(action)

    @property
    def primitive_index(self) -> int:
        """The primitive's index in ``PRIMITIVES`` (the networks' and the records' order)."""
        return PRIMITIVES.index(self.primitive)

    @property
    def cell(self) -> tuple[int, int, int]:
        """(rotation, row, col): where the action lies in its primitive's (R, H, W) Q maps."""
        return self.rotation, self.row, self.col

    def to_array(self) -> np.ndarray:
        """(4,) int64: ``(primitive index, rotation, row, col)``."""
        return np.array([self.primitive_index, self.rotation, self.row, self.col], dtype=np.int64)

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        array = self.to_array()
        return array if dtype is None else array.astype(dtype)


@dataclass(frozen=True)
class WorldAction:
    """A primitive at a world pose: x, y in metres (workspace frame), theta in radians."""

    primitive: str
    x: float
    y: float
    theta: float


@dataclass(frozen=True)
class ActionGrid:
    """The pixel actions of a map: R rotations (theta_r = r * 2 pi / R) over the cells of ``grid``; the R rotations
    of the primitives in ``half_turn`` span half a turn instead (theta_r = r * pi / R: a parallel-jaw grasp at
    theta + pi is the grasp at theta)."""

    rotations: int
    grid: MapGrid
    half_turn: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.rotations < 1:
            raise RomannetError(f"rotations must be >= 1, got {self.rotations}")
        unknown = [name for name in self.half_turn if name not in PRIMITIVES]
        if unknown:
            raise RomannetError(f"unknown primitive {unknown[0]!r} among the half-turn ones")

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) cells of the map."""
        return self.grid.shape

    @property
    def sizes(self) -> tuple[int, int, int, int]:
        """(primitives, R, H, W): the action space's extents."""
        return (len(PRIMITIVES), self.rotations, *self.shape)

    def theta(self, rotation: int, primitive: str) -> float:
        """The gripper yaw of ``primitive``'s rotation index ``rotation``, radians."""
        if primitive in self.half_turn:
            return rotation * math.pi / self.rotations
        return rotation * 2 * math.pi / self.rotations

    def pose(self, action: PixelAction) -> tuple[float, float, float]:
        """World (x, y, theta) of ``action`` (metres, radians); a cell or rotation off the grid is refused."""
        rows, cols = self.shape
        if not 0 <= action.row < rows or not 0 <= action.col < cols:
            raise RomannetError(f"pixel ({action.row}, {action.col}) is outside the {rows} x {cols} map")
        if not 0 <= action.rotation < self.rotations:
            raise RomannetError(f"rotation index {action.rotation} is not in 0..{self.rotations - 1}")
        x, y = self.grid.cell_center(action.row, action.col)
        return x, y, self.theta(action.rotation, action.primitive)

    def world(self, action: PixelAction) -> WorldAction:
        """The world action of a pixel action."""
        x, y = self.grid.cell_center(action.row, action.col)
        return WorldAction(action.primitive, x, y, self.theta(action.rotation, action.primitive))

    def nearest(self, action: WorldAction) -> PixelAction:
        """The pixel action nearest to a world action (its cell clipped to the map; a half-turn primitive's yaw
        taken modulo pi)."""
        row, col = self.grid.clip(*self.grid.cell_of(action.x, action.y))
        turn = math.pi if action.primitive in self.half_turn else 2 * math.pi
        rotation = round(action.theta / (turn / self.rotations)) % self.rotations
        return PixelAction(action.primitive, rotation, row, col)

    def snap(self, action: WorldAction) -> WorldAction:
        """The world action of the pixel action nearest to ``action``: what would run if it were chosen."""
        return self.world(self.nearest(action))
