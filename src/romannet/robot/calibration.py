"""The camera's pose in the robot's base frame (``romannet robot calibrate``), as VPG calibrates it, with an ArUco
marker for its checkerboard: the marker, fixed on the tool and facing the camera, is moved over a grid of
positions in the workspace; at each the camera finds its centre (OpenCV's ArUco detector, sub-pixel corners, the
centre where the diagonals cross) and reads the depth there. Each detection pairs the centre's point in the camera
frame, ``s * depth * ((u - cx) / fx, (v - cy) / fy, 1)``, with its point in the base frame, where the arm says the
tool is (plus the marker's offset on the tool). The camera-to-base transform is the rigid fit of the pairs (Kabsch),
and the depth scale s (the depth camera's scale error) the one in [0.8, 1.2] that minimises the fit's residual.

A calibration is refused in one line, and nothing is written, when fewer positions than the configured least saw
the marker, when the positions do not span a plane, or when the residual (RMS over the detections) exceeds the
configured bound.

The calibration file (JSON, ``romannet-calibration/1``): ``camera_to_base`` (4 x 4, metres), ``depth_scale``,
``residual_mm`` (RMS) and ``worst_mm``, ``detections`` of ``positions``, the camera's ``intrinsics`` and ``camera``
(what it was). The camera backends read the transform and the depth scale from it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar

from romannet.errors import RomannetError
from romannet.files import read_json_format, write_text_atomically
from romannet.robot.arm import Arm, Move, ToolPose
from romannet.robot.camera import CameraBackend, Intrinsics
from romannet.robot.config import CalibrationConfig, RobotConfig
from romannet.robot.safety import check_move, check_plan

CALIBRATION_FORMAT = "romannet-calibration/1"
_SCALE_RANGE = (0.8, 1.2)
_DEPTH_WINDOW = 2  # pixels either side of the marker's centre whose valid depths give its depth (their median)
_FLAT_SPAN = 0.01  # m: positions whose second spread is below this lie on a line, which leaves a turn unsolved


@dataclass(frozen=True)
class Calibration:
    """The camera's pose in the base frame and the depth correction."""

    #: (4, 4): camera frame (x right, y down, z forward) to base frame, metres.
    camera_to_base: np.ndarray
    #: True depth = depth_scale x the camera's depth.
    depth_scale: float
    #: The fit's residual over the detections: RMS and largest, millimetres.
    residual_mm: float
    worst_mm: float
    detections: int
    positions: int


@dataclass(frozen=True)
class Detection:
    """One position at which the camera saw the marker: its centre in the base frame (m, from the arm), its pixel
    (u, v) and the camera's depth there (m)."""

    marker: np.ndarray
    pixel: tuple[float, float]
    depth: float


def aruco() -> Any:
    """OpenCV's ArUco module (``opencv-contrib-python-headless``), refused in one line naming the extra."""
    try:
        import cv2
    except ImportError:
        raise RomannetError("calibration needs OpenCV's ArUco module: pip install 'romannet[robot]'") from None
    return cv2.aruco


def marker_dictionary(name: str) -> Any:
    """OpenCV's predefined ArUco dictionary ``name`` (e.g. ``DICT_4X4_50``)."""
    module = aruco()
    if not name.startswith("DICT_") or not hasattr(module, name):
        raise RomannetError(f"calibration.dictionary '{name}' is not one of OpenCV's ArUco dictionaries "
                            "(e.g. DICT_4X4_50, DICT_5X5_100, DICT_6X6_250)")
    return module.getPredefinedDictionary(getattr(module, name))


def marker_cells(config: CalibrationConfig) -> np.ndarray:
    """(n, n) bool: the marker's cells, black border included, True where black; row 0 at the top as printed."""
    dictionary = marker_dictionary(config.dictionary)
    cells = dictionary.markerSize + 2
    return aruco().generateImageMarker(dictionary, config.marker_id, cells) < 128


def find_marker(color: np.ndarray, config: CalibrationConfig) -> tuple[float, float] | None:
    """The pixel (u, v) of the configured marker's centre in a colour image (h, w, 3) uint8, where its diagonals
    cross (the centre under perspective); None if it is not seen."""
    module = aruco()
    parameters = module.DetectorParameters()
    parameters.cornerRefinementMethod = module.CORNER_REFINE_SUBPIX
    detector = module.ArucoDetector(marker_dictionary(config.dictionary), parameters)
    grey = np.ascontiguousarray(color[..., :3].mean(axis=2).astype(np.uint8))
    corners, ids, _ = detector.detectMarkers(grey)
    if ids is None:
        return None
    for found, marker_id in zip(corners, ids.reshape(-1), strict=True):
        if int(marker_id) == config.marker_id:
            a, b, c, d = np.asarray(found, np.float64).reshape(4, 2)
            return _crossing(a, c, b, d)
    return None


def _crossing(a: np.ndarray, c: np.ndarray, b: np.ndarray, d: np.ndarray) -> tuple[float, float]:
    """Where the lines a-c and b-d cross."""
    matrix = np.stack([c - a, b - d], axis=1)
    along, _ = np.linalg.solve(matrix, b - a)
    point = a + along * (c - a)
    return float(point[0]), float(point[1])


def depth_at(depth: np.ndarray, pixel: tuple[float, float]) -> float | None:
    """The median of the valid depths (m) within 2 pixels of ``pixel``; None if there is none."""
    u, v = round(pixel[0]), round(pixel[1])
    window = depth[max(v - _DEPTH_WINDOW, 0): v + _DEPTH_WINDOW + 1, max(u - _DEPTH_WINDOW, 0): u + _DEPTH_WINDOW + 1]
    valid = window[np.isfinite(window) & (window > 0)]
    return float(np.median(valid)) if valid.size else None


def rigid_fit(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The rotation and translation (4, 4) that best map points ``source`` (N, 3) onto ``target`` (N, 3) in the
    least-squares sense (Kabsch)."""
    source_centre, target_centre = source.mean(axis=0), target.mean(axis=0)
    u, _, vt = np.linalg.svd((source - source_centre).T @ (target - target_centre))
    flip = np.sign(np.linalg.det(vt.T @ u.T))
    rotation = vt.T @ np.diag([1.0, 1.0, flip]) @ u.T
    transform = np.eye(4)
    transform[:3, :3] = rotation
    transform[:3, 3] = target_centre - rotation @ source_centre
    return transform


def solve(detections: list[Detection], positions: int, intrinsics: Intrinsics,
          config: CalibrationConfig) -> Calibration:
    """The calibration of ``detections`` (of ``positions`` tried), refused in one line if it is not good enough."""
    if len(detections) < config.min_detections:
        raise RomannetError(f"calibration refused: the marker was seen at {len(detections)} of {positions} positions "
                            f"(at least {config.min_detections} needed): check calibration.dictionary, marker_id and "
                            "that the marker faces the camera; nothing was written")
    base = np.stack([detection.marker for detection in detections])
    spread = np.linalg.svd(base - base.mean(axis=0), compute_uv=False)
    if spread[1] < _FLAT_SPAN * math.sqrt(len(detections)):
        raise RomannetError("calibration refused: the positions that saw the marker lie on a line, which leaves the "
                            "camera's turn about it unknown; nothing was written")
    pixels = np.array([detection.pixel for detection in detections])
    rays = np.stack([(pixels[:, 0] - intrinsics.cx) / intrinsics.fx, (pixels[:, 1] - intrinsics.cy) / intrinsics.fy,
                     np.ones(len(detections))], axis=1)
    camera = rays * np.array([detection.depth for detection in detections])[:, None]

    def errors(scale: float) -> tuple[np.ndarray, np.ndarray]:
        transform = rigid_fit(scale * camera, base)
        fitted = scale * camera @ transform[:3, :3].T + transform[:3, 3]
        return transform, np.linalg.norm(fitted - base, axis=1)

    best = minimize_scalar(lambda scale: float(np.mean(errors(scale)[1] ** 2)), bounds=_SCALE_RANGE,
                           method="bounded", options={"xatol": 1e-7})
    scale = float(best.x)
    transform, residuals = errors(scale)
    rms, worst = 1000 * float(np.sqrt(np.mean(residuals**2))), 1000 * float(residuals.max())
    if rms > config.max_residual_mm:
        raise RomannetError(f"calibration refused: the residual is {rms:.1f} mm RMS (worst {worst:.1f} mm) over "
                            f"{len(detections)} detections, above the {config.max_residual_mm} mm bound: check "
                            "calibration.marker_offset and marker_size, and that the marker sits rigidly on the "
                            "tool; nothing was written")
    return Calibration(transform, scale, rms, worst, len(detections), positions)


def grid_poses(robot: RobotConfig) -> list[ToolPose]:
    """The tool's positions (yaw 0): ``calibration.grid`` points over the workspace shrunk by its margin, from the
    lowest layer to the highest, each layer in rows that turn back, so that every move is short."""
    config = robot.calibration
    (x_low, y_low), (x_high, y_high) = robot.workspace.inner(config.margin)
    xs = np.linspace(x_low, x_high, config.grid[0])
    ys = np.linspace(y_low, y_high, config.grid[1])
    heights = np.linspace(config.heights[0], config.heights[1], config.grid[2]) + robot.table_z
    poses = []
    for layer, z in enumerate(heights):
        for row, y in enumerate(ys if layer % 2 == 0 else ys[::-1]):
            for x in xs if (row + layer) % 2 == 0 else xs[::-1]:
                poses.append(ToolPose(float(x), float(y), float(z)))
    return poses


def marker_position(pose: ToolPose, offset: tuple[float, float, float]) -> np.ndarray:
    """(3,) the marker's centre in the base frame for the tool at ``pose``."""
    return pose.position + pose.rotation() @ np.asarray(offset, float)


def collect(arm: Arm, camera: CameraBackend, robot: RobotConfig,
            on_position: Callable[[int, bool], None] | None = None) -> tuple[list[Detection], int, Intrinsics]:
    """Move the marker over the grid and detect it at each position (``on_position(index, seen)`` after each);
    returns the detections, the positions tried and the camera's intrinsics. The whole path is checked by the
    safety envelope before the first move; the arm goes home at the end."""
    arm_config, config = robot.arm, robot.calibration
    moves = [Move(pose, arm_config.speed, arm_config.acceleration) for pose in grid_poses(robot)]
    home = Move(ToolPose(*arm_config.home), arm_config.speed, arm_config.acceleration)
    check_plan(robot.envelope, [*moves, home])
    detections: list[Detection] = []
    intrinsics = None
    for index, move in enumerate(moves):
        check_move(robot.envelope, move)
        arm.move(move)
        frame = camera.capture()
        intrinsics = frame.intrinsics
        pixel = find_marker(frame.color, config)
        depth = None if pixel is None else depth_at(frame.depth, pixel)
        if pixel is not None and depth is not None:
            detections.append(Detection(marker_position(arm.tool_pose(), config.marker_offset), pixel, depth))
        if on_position is not None:
            on_position(index, pixel is not None and depth is not None)
    arm.move(home)
    assert intrinsics is not None  # the grid has at least 4 positions
    return detections, len(moves), intrinsics


def save_calibration(calibration: Calibration, path: Path, intrinsics: Intrinsics, camera: str) -> None:
    """Write the calibration file (atomically)."""
    data = {"format": CALIBRATION_FORMAT, "camera_to_base": np.round(calibration.camera_to_base, 9).tolist(),
            "depth_scale": calibration.depth_scale, "residual_mm": calibration.residual_mm,
            "worst_mm": calibration.worst_mm, "detections": calibration.detections,
            "positions": calibration.positions, "intrinsics": intrinsics.as_dict(), "camera": camera}
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomically(path, json.dumps(data, indent=2) + "\n")


def load_calibration(path: Path) -> Calibration:
    """The calibration file at ``path``, refused in one line if missing or malformed."""
    data = read_json_format(path, CALIBRATION_FORMAT,
                            f"calibration file not found: {path} (run romannet robot calibrate)")
    try:
        transform = np.array(data["camera_to_base"], dtype=np.float64)
        calibration = Calibration(transform, float(data["depth_scale"]), float(data["residual_mm"]),
                                  float(data["worst_mm"]), int(data["detections"]), int(data["positions"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise RomannetError(f"{path}: a calibration needs camera_to_base, depth_scale, residual_mm, worst_mm, "
                            f"detections and positions ({exc!r})") from None
    if transform.shape != (4, 4) or not np.allclose(transform[:3, :3] @ transform[:3, :3].T, np.eye(3), atol=1e-6):
        raise RomannetError(f"{path}: camera_to_base is not a 4 x 4 rigid transform")
    return calibration
