"""Recorded sessions (``romannet robot record``) and the camera backend that plays them back, so that everything
downstream of the camera runs without hardware.

A session folder (``romannet-session/1``):

- ``session.json``: ``{"format": "romannet-session/1", "camera": what recorded it, "intrinsics": {"width",
  "height", "fx", "fy", "cx", "cy"} (pixels; pixel (u, v)'s centre at (u, v)), "camera_to_base": the camera's pose,
  4 x 4 metres, or null before a calibration, "frames": [{"color": "000000-color.png", "depth":
  "000000-depth.npy", "time": ISO 8601 UTC}, ...]}``;
- ``NNNNNN-color.png``: the colour image, 8-bit RGB;
- ``NNNNNN-depth.npy``: the depth image aligned to it, float32 metres along the optical axis (the calibration's
  depth scale applied; 0 where the camera had no reading).

``session.json`` is rewritten (atomically) after each frame, so that a recording cut short keeps what it has.
"""

from __future__ import annotations

import io
import json
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from romannet.errors import RomannetError
from romannet.files import read_json_format, write_new_file, write_text_atomically
from romannet.robot.camera import CameraBackend, Frame, Intrinsics

SESSION_FORMAT = "romannet-session/1"
SESSION_NAME = "session.json"


class SessionEnded(RomannetError):
    """A recorded session has no frame left to play."""


def record_session(camera: CameraBackend, folder: Path, frames: int,
                   between: Callable[[int], None] | None = None) -> int:
    """Record ``frames`` frames of ``camera`` into the new session ``folder`` (a folder that holds a session is
    refused); ``between(index)`` runs before each frame (a wait, a change of scene). Returns the frames written."""
    if (folder / SESSION_NAME).exists():
        raise RomannetError(f"{folder} already holds a recorded session: use another --out")
    folder.mkdir(parents=True, exist_ok=True)
    index: dict[str, Any] = {"format": SESSION_FORMAT, "camera": camera.name, "frames": []}
    for number in range(frames):
        if between is not None:
            between(number)
        frame = camera.capture()
        color_name, depth_name = f"{number:06d}-color.png", f"{number:06d}-depth.npy"
        write_new_file(folder / color_name, _png(frame.color))
        buffer = io.BytesIO()
        np.save(buffer, frame.depth.astype(np.float32))
        write_new_file(folder / depth_name, buffer.getvalue())
        pose = None if frame.camera_to_base is None else np.asarray(frame.camera_to_base).tolist()
        index.update(intrinsics=frame.intrinsics.as_dict(), camera_to_base=pose)
        index["frames"].append({"color": color_name, "depth": depth_name,
                                "time": datetime.now(UTC).isoformat(timespec="milliseconds")})
        write_text_atomically(folder / SESSION_NAME, json.dumps(index, indent=2) + "\n")
    return frames


def _png(color: np.ndarray) -> bytes:
    import imageio.v3 as iio

    return iio.imwrite("<bytes>", np.ascontiguousarray(color, dtype=np.uint8), extension=".png")


class RecordedCamera:
    """A camera backend that plays a session folder, one frame per capture, in order; after the last,
    :class:`SessionEnded`."""

    def __init__(self, folder: Path) -> None:
        path = folder / SESSION_NAME
        index = read_json_format(path, SESSION_FORMAT, f"{folder} is not a recorded session (no {SESSION_NAME})")
        self.folder, self.name = folder, str(folder)
        self.intrinsics = Intrinsics.from_dict(index.get("intrinsics"), str(path))
        pose = index.get("camera_to_base")
        self.camera_to_base = None if pose is None else np.array(pose, dtype=np.float64)
        self.frames: list[dict[str, str]] = index.get("frames", [])
        self.played = 0

    def capture(self) -> Frame:
        if self.played >= len(self.frames):
            raise SessionEnded(f"the session {self.folder} has no frame left ({len(self.frames)} played)")
        entry = self.frames[self.played]
        self.played += 1
        import imageio.v3 as iio

        try:
            color = np.asarray(iio.imread(self.folder / entry["color"]))[..., :3]
            depth = np.load(self.folder / entry["depth"]).astype(np.float32)
        except (OSError, KeyError, ValueError) as exc:
            raise RomannetError(f"{self.folder}: frame {self.played - 1} cannot be read ({exc})") from None
        return Frame(color, depth, self.intrinsics, self.camera_to_base)

    def close(self) -> None:
        """Nothing to release."""
