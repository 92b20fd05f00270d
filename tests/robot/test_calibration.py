"""Calibration in the simulation: an ArUco marker rendered on the simulated tool, moved over the grid."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from romannet.cli import main
from romannet.config import load_config
from romannet.errors import RomannetError
from romannet.robot.calibration import collect, load_calibration, marker_cells, solve
from romannet.robot.simulated import SimArm, SimCamera, SimWorld
from tests.robot.conftest import FAST_TOML


def pose_error(solved: np.ndarray, true: np.ndarray) -> tuple[float, float]:
    """(millimetres, degrees) between two camera poses."""
    turn = solved[:3, :3].T @ true[:3, :3]
    angle = math.degrees(math.acos(np.clip((np.trace(turn) - 1) / 2, -1.0, 1.0)))
    return 1000 * float(np.linalg.norm(solved[:3, 3] - true[:3, 3])), angle


def test_robot_calibrate_finds_the_simulated_cameras_pose_within_2_mm_and_half_a_degree(tmp_path, capsys, robot):
    toml = tmp_path / "robot.toml"
    toml.write_text(FAST_TOML)
    out = tmp_path / "calibration.json"
    assert main(["robot", "calibrate", "--config", str(toml), "--arm", "sim", "--camera", "sim", "--out",
                 str(out)]) == 0
    assert "from 18 of 18 positions: residual" in capsys.readouterr().out
    saved = json.loads(out.read_text())
    assert saved["format"] == "romannet-calibration/1" and saved["residual_mm"] < 1.5
    calibration = load_calibration(out)
    world = SimWorld(robot, load_config("cpu").sim, seed=0)
    millimetres, degrees = pose_error(calibration.camera_to_base, SimCamera(world).true_pose)
    assert millimetres < 2.0 and degrees < 0.5
    assert calibration.depth_scale == pytest.approx(1.0, abs=0.005)
    world.close()


@pytest.fixture(scope="module")
def detections():
    """The detections of one simulated calibration (CPU preset camera), and its camera's intrinsics."""
    from romannet.robot.config import ArmConfig, RobotConfig

    robot = replace(RobotConfig(), arm=ArmConfig(speed=1.0, approach_speed=0.25, acceleration=1.0))
    world = SimWorld(robot, load_config("cpu").sim, seed=0)
    world.mount_marker(marker_cells(robot.calibration), robot.calibration.marker_size,
                       robot.calibration.marker_offset)
    found, positions, intrinsics = collect(SimArm(world, robot), SimCamera(world), robot)
    world.close()
    return found, positions, intrinsics, robot.calibration


def test_a_corrupted_detection_set_is_refused_in_one_line(detections):
    found, positions, intrinsics, config = detections
    assert positions == 18 and len(found) == 18
    assert solve(found, positions, intrinsics, config).residual_mm < 1.5
    corrupted = [replace(d, pixel=(d.pixel[0] + 12.0, d.pixel[1])) if k % 4 == 0 else d for k, d in enumerate(found)]
    with pytest.raises(RomannetError, match=r"calibration refused: the residual is .* above the 3.0 mm bound"):
        solve(corrupted, positions, intrinsics, config)
    with pytest.raises(RomannetError, match="the marker was seen at 5 of 18 positions .at least 8 needed"):
        solve(found[:5], positions, intrinsics, config)
    line = [d for d in found if abs(d.marker[1] - found[0].marker[1]) < 0.01 and abs(d.marker[2] - found[0].marker[2])
            < 0.01]
    with pytest.raises(RomannetError, match="lie on a line"):
        solve(line * 3, positions, intrinsics, replace(config, min_detections=4))


def test_a_malformed_calibration_file_is_refused_in_one_line(tmp_path):
    path = tmp_path / "calibration.json"
    with pytest.raises(RomannetError, match="calibration file not found: .*run romannet robot calibrate"):
        load_calibration(path)
    path.write_text(json.dumps({"format": "romannet-calibration/1", "camera_to_base": np.ones((4, 4)).tolist(),
                                "depth_scale": 1, "residual_mm": 0, "worst_mm": 0, "detections": 9,
                                "positions": 9}))
    with pytest.raises(RomannetError, match="camera_to_base is not a 4 x 4 rigid transform"):
        load_calibration(path)
