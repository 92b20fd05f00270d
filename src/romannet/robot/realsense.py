"""The RealSense camera backend (the paper's D415), on ``pyrealsense2``, imported when the camera is opened
(``pip install 'romannet[robot]'``): colour (RGB8) and depth (Z16) streams at the configured size and rate, depth
aligned to colour, the colour stream's intrinsics and the device's depth scale; an observation averages the last
``camera.frames`` depth frames (each pixel over its valid readings) and takes the latest colour frame. The
calibration file gives the pose in the base frame and the depth correction.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from romannet.errors import RomannetError
from romannet.robot.calibration import Calibration
from romannet.robot.camera import Frame, Intrinsics
from romannet.robot.config import CameraSettings

_WARM_UP = 15  # frames dropped at start, while the auto exposure settles
_TIMEOUT_MS = 5000


def import_pyrealsense2() -> Any:
    """``pyrealsense2``, refused in one line naming the extra."""
    try:
        import pyrealsense2
    except ImportError:
        raise RomannetError("the RealSense camera needs pyrealsense2: pip install 'romannet[robot]'") from None
    return pyrealsense2


def average_depth(depths: list[np.ndarray]) -> np.ndarray:
    """(h, w) float32: each pixel's mean over the frames where it has a reading (> 0), 0 where none has."""
    stack = np.stack(depths).astype(np.float64)
    valid = stack > 0
    counts = valid.sum(axis=0)
    mean = np.where(counts > 0, (stack * valid).sum(axis=0) / np.maximum(counts, 1), 0.0)
    return mean.astype(np.float32)


class RealSenseCamera:
    """The RealSense of serial ``settings.serial`` (or the only one connected), calibrated by ``calibration``."""

    def __init__(self, settings: CameraSettings, calibration: Calibration | None) -> None:
        rs = import_pyrealsense2()
        self.settings, self.calibration = settings, calibration
        serials = [device.get_info(rs.camera_info.serial_number) for device in rs.context().query_devices()]
        if not serials:
            raise RomannetError("no RealSense camera found: is it plugged in (a USB 3 port) and not in use by "
                                "another program?")
        if settings.serial and settings.serial not in serials:
            raise RomannetError(f"no RealSense camera with serial {settings.serial} (found: {', '.join(serials)})")
        if not settings.serial and len(serials) > 1:
            raise RomannetError(f"{len(serials)} RealSense cameras are connected ({', '.join(serials)}): name one "
                                "in robot.toml's camera.serial")
        serial = settings.serial or serials[0]
        self.name = f"realsense {serial}"
        config = rs.config()
        config.enable_device(serial)
        config.enable_stream(rs.stream.depth, settings.width, settings.height, rs.format.z16, settings.fps)
        config.enable_stream(rs.stream.color, settings.width, settings.height, rs.format.rgb8, settings.fps)
        self.pipeline = rs.pipeline()
        try:
            profile = self.pipeline.start(config)
        except RuntimeError as exc:
            raise RomannetError(f"the RealSense {serial} refused {settings.width} x {settings.height} at "
                                f"{settings.fps} fps: {exc}") from None
        self.depth_units = profile.get_device().first_depth_sensor().get_depth_scale()  # metres per Z16 unit
        self.align = rs.align(rs.stream.color)
        colour = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
        self.intrinsics = Intrinsics(colour.width, colour.height, colour.fx, colour.fy, colour.ppx, colour.ppy)
        for _ in range(_WARM_UP):
            self.pipeline.wait_for_frames(_TIMEOUT_MS)

    def capture(self) -> Frame:
        depths, color = [], None
        for _ in range(self.settings.frames):
            try:
                aligned = self.align.process(self.pipeline.wait_for_frames(_TIMEOUT_MS))
            except RuntimeError as exc:
                raise RomannetError(f"the {self.name} sent no frame: {exc}") from None
            depths.append(np.asanyarray(aligned.get_depth_frame().get_data()) * self.depth_units)
            color = np.asanyarray(aligned.get_color_frame().get_data()).copy()
        scale = 1.0 if self.calibration is None else self.calibration.depth_scale
        pose = None if self.calibration is None else self.calibration.camera_to_base
        return Frame(color, average_depth(depths) * np.float32(scale), self.intrinsics, pose)

    def close(self) -> None:
        self.pipeline.stop()
