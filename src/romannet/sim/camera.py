"""The simulated RGB-D camera: a pinhole camera rendered with PyBullet's TinyRenderer (no display needed)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet

from romannet.sim.config import CameraConfig
from romannet.sim.heightmap import depth_to_points, pixel_rays


@dataclass(frozen=True)
class CameraImage:
    """One RGB-D frame: colour (h, w, 3) uint8 and metric depth along the optical axis (h, w) float32 metres."""

    color: np.ndarray
    depth: np.ndarray


class Camera:
    """A fixed pinhole camera; the principal point is the image centre (cx = w / 2, cy = h / 2)."""

    def __init__(self, config: CameraConfig) -> None:
        self.config = config
        eye = np.array(config.position, float)
        forward = np.array(config.target, float) - eye
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, np.array(config.up, float))
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        #: 4 x 4 transform from the camera frame (x right, y down, z forward) to the world frame.
        self.camera_to_world = np.eye(4)
        self.camera_to_world[:3, :3] = np.stack([right, down, forward], axis=1)
        self.camera_to_world[:3, 3] = eye
        self._rays = pixel_rays(config.width, config.height, config.fx, config.fy, self.camera_to_world)
        self._view = pybullet.computeViewMatrix(config.position, config.target, config.up)
        self._projection = self._projection_matrix(config)

    @staticmethod
    def _projection_matrix(config: CameraConfig) -> list[float]:
        """OpenGL projection matrix (column-major) of the intrinsics fx, fy and the clip planes."""
        near, far = config.near, config.far
        a = 2 * config.fx / config.width
        b = 2 * config.fy / config.height
        c = -(far + near) / (far - near)
        d = -2 * far * near / (far - near)
        return [a, 0, 0, 0, 0, b, 0, 0, 0, 0, c, -1, 0, 0, d, 0]

    def render(self, client: int, rng: np.random.Generator | None = None) -> CameraImage:
        """Render the scene of physics client ``client``; ``rng`` draws the optional depth noise."""
        config = self.config
        _, _, rgba, depth_buffer, _ = pybullet.getCameraImage(
            config.width,
            config.height,
            viewMatrix=self._view,
            projectionMatrix=self._projection,
            shadow=0,
            renderer=pybullet.ER_TINY_RENDERER,
            flags=pybullet.ER_NO_SEGMENTATION_MASK,
            physicsClientId=client,
        )
        rgba = np.asarray(rgba, dtype=np.uint8).reshape(config.height, config.width, 4)
        buffer = np.asarray(depth_buffer, dtype=np.float32).reshape(config.height, config.width)
        near, far = config.near, config.far
        depth = (far * near / (far - (far - near) * buffer)).astype(np.float32)
        if config.depth_noise_std > 0:
            if rng is None:
                raise ValueError("depth noise is on but no random generator was given")
            depth = depth + rng.normal(0.0, config.depth_noise_std, depth.shape).astype(np.float32)
        return CameraImage(color=np.ascontiguousarray(rgba[..., :3]), depth=depth)

    def points(self, image: CameraImage) -> np.ndarray:
        """The frame's points in the world frame, (h * w, 3) metres, row-major like its pixels."""
        return depth_to_points(image.depth, self._rays, self.camera_to_world[:3, 3])
