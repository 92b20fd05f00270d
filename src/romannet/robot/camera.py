"""The robot's camera: frames (colour and metric depth aligned to it, the intrinsics, the camera's pose in the base
frame) from a backend (RealSense, a recorded session, the simulated camera), and the height maps built from them
with the simulation's code (back-projection along the pixels' rays, the highest point winning each cell).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from romannet.errors import RomannetError
from romannet.sim.heightmap import MapGrid, depth_to_points, pixel_rays, project_heightmap


@dataclass(frozen=True)
class Intrinsics:
    """A pinhole camera: image size (pixels), focal lengths and principal point (pixels; pixel (u, v)'s centre at
    (u, v), OpenCV's convention)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def as_dict(self) -> dict[str, Any]:
        return {"width": self.width, "height": self.height, "fx": self.fx, "fy": self.fy, "cx": self.cx,
                "cy": self.cy}

    @classmethod
    def from_dict(cls, data: Any, where: str) -> Intrinsics:
        """The intrinsics of a JSON table (a session's, a calibration's); ``where`` names it in a refusal."""
        try:
            return cls(int(data["width"]), int(data["height"]), float(data["fx"]), float(data["fy"]),
                       float(data["cx"]), float(data["cy"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise RomannetError(f"{where}: the intrinsics are not a table of width, height, fx, fy, cx, cy "
                                f"({exc!r})") from None


@dataclass(frozen=True)
class Frame:
    """One RGB-D frame: colour (h, w, 3) uint8, depth (h, w) float32 metres along the optical axis aligned to the
    colour image (0 where the camera has no reading; the calibration's depth scale applied), the intrinsics, and
    the camera-to-base transform (4, 4) (None before a calibration)."""

    color: np.ndarray
    depth: np.ndarray
    intrinsics: Intrinsics
    camera_to_base: np.ndarray | None


class CameraBackend(Protocol):
    """A source of frames."""

    #: What the frames come from, for records ("sim", "realsense 123456789012", a session's folder).
    name: str

    def capture(self) -> Frame:
        """The scene now (a recorded session: its next frame)."""
        ...

    def close(self) -> None:
        """Release the device."""


class Projector:
    """Frames into the colour and height maps of ``grid``: heights in metres above the table (the base frame's
    ``table_z``), clipped to [0, ``max_height``]. The pixels' rays are kept for the next frame of the same camera."""

    def __init__(self, grid: MapGrid, max_height: float, table_z: float) -> None:
        self.grid, self.max_height, self.table_z = grid, max_height, table_z
        self._rays: tuple[bytes, np.ndarray] | None = None

    def maps(self, frame: Frame) -> tuple[np.ndarray, np.ndarray]:
        """(colour map (H, W, 3) uint8, height map (H, W) float32 metres) of ``frame``."""
        pose = frame.camera_to_base
        if pose is None:
            raise RomannetError("the camera has no pose in the robot's base frame: calibrate it (romannet robot "
                                "calibrate) and name the file in robot.toml's camera.calibration")
        intrinsics = frame.intrinsics
        if frame.depth.shape != (intrinsics.height, intrinsics.width) or frame.color.shape[:2] != frame.depth.shape:
            raise RomannetError(f"a {frame.color.shape[1]} x {frame.color.shape[0]} colour and {frame.depth.shape[1]}"
                                f" x {frame.depth.shape[0]} depth frame do not match the {intrinsics.width} x "
                                f"{intrinsics.height} intrinsics")
        key = repr(intrinsics).encode() + np.asarray(pose, np.float64).tobytes()
        if self._rays is None or self._rays[0] != key:
            rays = pixel_rays(intrinsics.width, intrinsics.height, intrinsics.fx, intrinsics.fy, pose,
                              (intrinsics.cx, intrinsics.cy))
            self._rays = (key, rays)
        origin = np.asarray(pose[:3, 3], np.float64) - np.array([0.0, 0.0, self.table_z])
        depth = frame.depth.reshape(-1)
        valid = np.isfinite(depth) & (depth > 0)  # no reading: no point (it would sit at the camera)
        points = depth_to_points(frame.depth, self._rays[1], origin)[valid]
        return project_heightmap(points, frame.color.reshape(-1, 3)[valid], self.grid, self.max_height)
