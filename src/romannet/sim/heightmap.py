"""Orthographic colour and height maps of the workspace, built from back-projected RGB-D images.

Convention: map cell [i, j] covers x = x_min + (j + 0.5) res, y = y_min + (i + 0.5) res (metres), so columns run
along +x and rows along +y; the map is (H, W) = (y extent / res, x extent / res) cells (the paper's workspace:
x_min = y_min = -0.224 m). Heights are metres above the table, empty cells 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from romannet.errors import RomannetError
from romannet.sim.config import WorkspaceConfig


@dataclass(frozen=True)
class MapGrid:
    """The grid of the height map over the workspace rectangle: resolution (m / cell), (H, W) cells."""

    resolution: float
    workspace: WorkspaceConfig = field(default_factory=WorkspaceConfig)

    def __post_init__(self) -> None:
        if self.resolution <= 0:
            raise RomannetError(f"heightmap resolution {self.resolution} m must be positive")
        for side in (self.workspace.x, self.workspace.y):
            cells = (side[1] - side[0]) / self.resolution
            if abs(cells - round(cells)) > 1e-6:
                raise RomannetError(
                    f"heightmap resolution {self.resolution} m does not divide the "
                    f"{side[1] - side[0]:g} m side of the workspace"
                )

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) of the maps: rows along y, columns along x."""
        (x_low, x_high), (y_low, y_high) = self.workspace.x, self.workspace.y
        return (round((y_high - y_low) / self.resolution), round((x_high - x_low) / self.resolution))

    def cell_center(self, i: float, j: float) -> tuple[float, float]:
        """World (x, y) in metres of the centre of cell [i, j]."""
        return (self.workspace.x[0] + (j + 0.5) * self.resolution, self.workspace.y[0] + (i + 0.5) * self.resolution)

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """The cell [i, j] that contains world point (x, y); may lie outside the map."""
        return (
            int(np.floor((y - self.workspace.y[0]) / self.resolution)),
            int(np.floor((x - self.workspace.x[0]) / self.resolution)),
        )

    def clip(self, i: int, j: int) -> tuple[int, int]:
        """The cell of the map nearest to [i, j]."""
        rows, cols = self.shape
        return min(max(i, 0), rows - 1), min(max(j, 0), cols - 1)


def pixel_rays(width: int, height: int, fx: float, fy: float, camera_to_world: np.ndarray,
               principal: tuple[float, float] | None = None) -> np.ndarray:
    """World-frame direction of every pixel, scaled to unit depth along the optical axis, (h * w, 3) row-major.

    The camera frame is x right, y down, z forward. ``principal`` is the principal point (cx, cy) in pixels, pixel
    (u, v)'s centre at (u, v) (OpenCV's and RealSense's convention); None: the image centre, (w / 2 - 0.5,
    h / 2 - 0.5), as the simulated camera renders. A point at depth d is then ``origin + d * ray``.
    """
    cx, cy = (width / 2 - 0.5, height / 2 - 0.5) if principal is None else principal
    u = (np.arange(width, dtype=np.float64) - cx) / fx
    v = (np.arange(height, dtype=np.float64) - cy) / fy
    grid_u, grid_v = np.meshgrid(u, v)
    rays_camera = np.stack([grid_u, grid_v, np.ones_like(grid_u)], axis=-1).reshape(-1, 3)
    return (rays_camera @ camera_to_world[:3, :3].T).astype(np.float32)


def depth_to_points(depth: np.ndarray, rays: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """Back-project a metric depth image (h, w) along its pixel rays (h * w, 3) to world points (h * w, 3)."""
    return origin.astype(np.float32) + depth.reshape(-1, 1) * rays


def project_heightmap(
    points: np.ndarray, colors: np.ndarray, grid: MapGrid, max_height: float
) -> tuple[np.ndarray, np.ndarray]:
    """Orthographic projection of one view's world points (N, 3) with colours (N, 3) uint8 onto the map grid.

    The highest point wins each cell. Returns (colour map (H, W, 3) uint8, height map (H, W) float32 metres in
    [0, max_height]); cells no point falls in are 0 and black.
    """
    return fuse_views([(points, colors)], grid, max_height)


def fuse_views(
    views: Sequence[tuple[np.ndarray, np.ndarray]], grid: MapGrid, max_height: float
) -> tuple[np.ndarray, np.ndarray]:
    """Project several views (world points (N, 3), colours (N, 3) uint8 each) and fuse them into one map.

    Each view's highest point wins its cells; the fused height is the highest over the views and the fused
    colour the mean over the views whose points fall in the cell (rounded). Returns (colour map (H, W, 3) uint8,
    height map (H, W) float32 metres in [0, max_height]); cells no view sees are 0 and black.
    """
    rows, cols = grid.shape
    height_map = np.zeros(rows * cols, dtype=np.float32)
    color_sum = np.zeros((rows * cols, 3), dtype=np.float64)
    seen_by = np.zeros(rows * cols, dtype=np.int64)
    for points, colors in views:
        flat, heights, view_colors = _cells_hit(points, colors, grid, max_height)
        view_height = np.zeros(rows * cols, dtype=np.float32)
        np.maximum.at(view_height, flat, heights)
        # The colour of a cell is that of a point at the view's winning height there.
        winners = heights >= view_height[flat]
        view_color = np.zeros((rows * cols, 3), dtype=np.uint8)
        view_color[flat[winners]] = view_colors[winners]
        seen = np.zeros(rows * cols, dtype=bool)
        seen[flat] = True
        np.maximum(height_map, view_height, out=height_map)
        color_sum[seen] += view_color[seen]
        seen_by += seen
    color_map = np.zeros((rows * cols, 3), dtype=np.uint8)
    seen = seen_by > 0
    color_map[seen] = np.round(color_sum[seen] / seen_by[seen, None]).astype(np.uint8)
    return color_map.reshape(rows, cols, 3), height_map.reshape(rows, cols)


def _cells_hit(
    points: np.ndarray, colors: np.ndarray, grid: MapGrid, max_height: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The flat cell index (i * W + j), clipped height (m) and colour of every point that falls on the map."""
    rows, cols = grid.shape
    i = np.floor((points[:, 1] - grid.workspace.y[0]) / grid.resolution).astype(np.int64)
    j = np.floor((points[:, 0] - grid.workspace.x[0]) / grid.resolution).astype(np.int64)
    inside = (i >= 0) & (i < rows) & (j >= 0) & (j < cols)
    heights = np.clip(points[inside, 2], 0.0, max_height).astype(np.float32)
    return i[inside] * cols + j[inside], heights, colors[inside]


def surface_height(height: np.ndarray, grid: MapGrid, x: float, y: float) -> float:
    """The height map's value (m) at workspace point (x, y) (its cell clipped to the map)."""
    i, j = grid.clip(*grid.cell_of(x, y))
    return float(height[i, j])


def clearance_height(height: np.ndarray, grid: MapGrid, x: float, y: float, radius: float) -> float:
    """The highest surface (m) of the height map within ``radius`` metres of (x, y): a tool can start above it."""
    i, j = grid.cell_of(x, y)
    cells = math.ceil(radius / grid.resolution)
    height_cells, width_cells = grid.shape
    rows = slice(max(i - cells, 0), max(min(i + cells + 1, height_cells), 0))
    cols = slice(max(j - cells, 0), max(min(j + cells + 1, width_cells), 0))
    window = height[rows, cols]
    return float(window.max()) if window.size else 0.0


def changed_cells(before: np.ndarray, after: np.ndarray, low: float = 0.01, high: float = 0.3) -> int:
    """Number of height-map cells whose height changed by between ``low`` and ``high`` metres (VPG's test)."""
    difference = np.abs(after - before)
    return int(np.count_nonzero((difference > low) & (difference < high)))


def change_threshold_cells(resolution: float, reference_cells: int = 300, reference_resolution: float = 0.002) -> int:
    """VPG's 300 changed cells at 0.002 m / cell, as the same area at another resolution (at least 1 cell)."""
    return max(1, round(reference_cells * (reference_resolution / resolution) ** 2))
