"""Orthographic colour and height maps of the workspace, built from a back-projected RGB-D image.

Convention: map cell [i, j] covers x = -0.224 + (j + 0.5) res, y = -0.224 + (i + 0.5) res (metres, workspace
frame), so columns run along +x and rows along +y. Heights are metres above the table, empty cells 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from romannet.errors import RomannetError
from romannet.sim.config import WORKSPACE_SIZE


@dataclass(frozen=True)
class MapGrid:
    """The square grid of the height map: resolution (m / cell) and size (cells a side)."""

    resolution: float

    def __post_init__(self) -> None:
        cells = WORKSPACE_SIZE / self.resolution
        if self.resolution <= 0 or abs(cells - round(cells)) > 1e-6:
            raise RomannetError(
                f"heightmap resolution {self.resolution} m does not divide the {WORKSPACE_SIZE} m workspace"
            )

    @property
    def size(self) -> int:
        """Cells a side."""
        return round(WORKSPACE_SIZE / self.resolution)

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) of the maps."""
        return (self.size, self.size)

    def cell_center(self, i: float, j: float) -> tuple[float, float]:
        """Workspace (x, y) in metres of the centre of cell [i, j]."""
        half = WORKSPACE_SIZE / 2
        return (-half + (j + 0.5) * self.resolution, -half + (i + 0.5) * self.resolution)

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """The cell [i, j] that contains workspace point (x, y); may lie outside the map."""
        half = WORKSPACE_SIZE / 2
        return (int(np.floor((y + half) / self.resolution)), int(np.floor((x + half) / self.resolution)))


def pixel_rays(width: int, height: int, fx: float, fy: float, camera_to_world: np.ndarray) -> np.ndarray:
    """World-frame direction of every pixel, scaled to unit depth along the optical axis, (h * w, 3) row-major.

    The camera frame is x right, y down, z forward; the principal point is the image centre and pixel (u, v)
    is sampled at its centre (u + 0.5, v + 0.5). A point at depth d is then ``origin + d * ray``.
    """
    u = (np.arange(width, dtype=np.float64) + 0.5 - width / 2) / fx
    v = (np.arange(height, dtype=np.float64) + 0.5 - height / 2) / fy
    grid_u, grid_v = np.meshgrid(u, v)
    rays_camera = np.stack([grid_u, grid_v, np.ones_like(grid_u)], axis=-1).reshape(-1, 3)
    return (rays_camera @ camera_to_world[:3, :3].T).astype(np.float32)


def depth_to_points(depth: np.ndarray, rays: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """Back-project a metric depth image (h, w) along its pixel rays (h * w, 3) to world points (h * w, 3)."""
    return origin.astype(np.float32) + depth.reshape(-1, 1) * rays


def project_heightmap(
    points: np.ndarray, colors: np.ndarray, grid: MapGrid, max_height: float
) -> tuple[np.ndarray, np.ndarray]:
    """Orthographic projection of world points (N, 3) with colours (N, 3) uint8 onto the map grid.

    The highest point wins each cell. Returns (colour map (H, W, 3) uint8, height map (H, W) float32 metres in
    [0, max_height]); cells no point falls in are 0 and black.
    """
    i = np.floor((points[:, 1] + WORKSPACE_SIZE / 2) / grid.resolution).astype(np.int64)
    j = np.floor((points[:, 0] + WORKSPACE_SIZE / 2) / grid.resolution).astype(np.int64)
    inside = (i >= 0) & (i < grid.size) & (j >= 0) & (j < grid.size)
    flat = i[inside] * grid.size + j[inside]
    heights = np.clip(points[inside, 2], 0.0, max_height).astype(np.float32)
    height_map = np.zeros(grid.size * grid.size, dtype=np.float32)
    np.maximum.at(height_map, flat, heights)
    # The colour of a cell is that of a point at the cell's winning height.
    winners = heights >= height_map[flat]
    color_map = np.zeros((grid.size * grid.size, 3), dtype=np.uint8)
    color_map[flat[winners]] = colors[inside][winners]
    return color_map.reshape(grid.size, grid.size, 3), height_map.reshape(grid.shape)


def changed_cells(before: np.ndarray, after: np.ndarray, low: float = 0.01, high: float = 0.3) -> int:
    """Number of height-map cells whose height changed by between ``low`` and ``high`` metres (VPG's test)."""
    difference = np.abs(after - before)
    return int(np.count_nonzero((difference > low) & (difference < high)))


def change_threshold_cells(resolution: float, reference_cells: int = 300, reference_resolution: float = 0.002) -> int:
    """VPG's 300 changed cells at 0.002 m / cell, as the same area at another resolution (at least 1 cell)."""
    return max(1, round(reference_cells * (reference_resolution / resolution) ** 2))
