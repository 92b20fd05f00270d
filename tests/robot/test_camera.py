import json
import sys
import types

import numpy as np
import pytest

from romannet.errors import RomannetError
from romannet.robot.bench import RobotBench
from romannet.robot.camera import Frame, Intrinsics, Projector
from romannet.robot.realsense import RealSenseCamera, average_depth
from romannet.robot.session import RecordedCamera, SessionEnded, record_session
from romannet.robot.simulated import SimCamera, SimWorld
from romannet.sim.heightmap import pixel_rays
from romannet.tasks import make_task


def test_a_session_recorded_from_the_simulated_camera_plays_back_the_same_frames_and_maps(tmp_path, robot,
                                                                                        bin_config):
    world = SimWorld(robot, bin_config.sim, seed=0)
    make_task("bin-picking", objects=2).reset(world.bench)
    camera = SimCamera(world)
    live = camera.capture()
    assert record_session(camera, tmp_path / "session", 2) == 2
    index = json.loads((tmp_path / "session" / "session.json").read_text())
    assert index["format"] == "romannet-session/1" and len(index["frames"]) == 2
    assert index["intrinsics"] == {"width": 320, "height": 240, "fx": 309.31, "fy": 309.31, "cx": 159.5, "cy": 119.5}
    recorded = RecordedCamera(tmp_path / "session")
    played = recorded.capture()
    np.testing.assert_array_equal(played.color, live.color)
    np.testing.assert_allclose(played.depth, live.depth, atol=1e-4)  # the scene settled further in between
    np.testing.assert_allclose(played.camera_to_base, camera.true_pose)
    bench = RobotBench(robot, bin_config.sim.heightmap, RecordedCamera(tmp_path / "session"), None)
    np.testing.assert_allclose(bench.observe().height, world.bench.observe().height, atol=1e-4)
    recorded.capture()
    with pytest.raises(SessionEnded, match="no frame left"):
        recorded.capture()
    with pytest.raises(RomannetError, match="already holds a recorded session"):
        record_session(camera, tmp_path / "session", 1)
    with pytest.raises(RomannetError, match="is not a recorded session"):
        RecordedCamera(tmp_path)
    world.close()


def test_rays_take_the_principal_point_and_frames_without_a_pose_make_no_maps(bin_config, robot):
    rays = pixel_rays(8, 6, 10.0, 10.0, np.eye(4), principal=(2.0, 4.0)).reshape(6, 8, 3)
    np.testing.assert_allclose(rays[4, 2], [0.0, 0.0, 1.0])
    np.testing.assert_allclose(pixel_rays(8, 6, 10.0, 10.0, np.eye(4)), pixel_rays(8, 6, 10.0, 10.0, np.eye(4),
                                                                                   principal=(3.5, 2.5)))
    projector = Projector(RobotBench(robot, bin_config.sim.heightmap, None, None).grid, 0.4, 0.0)
    frame = Frame(np.zeros((6, 8, 3), np.uint8), np.ones((6, 8), np.float32), Intrinsics(8, 6, 10, 10, 3.5, 2.5),
                  None)
    with pytest.raises(RomannetError, match="no pose in the robot's base frame: calibrate it"):
        projector.maps(frame)


class FakeRealSense(types.ModuleType):
    """pyrealsense2 with no device connected."""

    camera_info = types.SimpleNamespace(serial_number="serial")

    def __init__(self, serials):
        super().__init__("pyrealsense2")
        self.serials = serials

    def context(self):
        devices = [types.SimpleNamespace(get_info=lambda _key, s=s: s) for s in self.serials]
        return types.SimpleNamespace(query_devices=lambda: devices)


def test_the_realsense_backend_says_what_is_missing_in_one_line(monkeypatch, robot):
    monkeypatch.setitem(sys.modules, "pyrealsense2", None)
    with pytest.raises(RomannetError, match=r"needs pyrealsense2: pip install 'romannet\[robot\]'"):
        RealSenseCamera(robot.camera, None)
    monkeypatch.setitem(sys.modules, "pyrealsense2", FakeRealSense([]))
    with pytest.raises(RomannetError, match="no RealSense camera found"):
        RealSenseCamera(robot.camera, None)
    monkeypatch.setitem(sys.modules, "pyrealsense2", FakeRealSense(["111", "222"]))
    with pytest.raises(RomannetError, match=r"2 RealSense cameras are connected \(111, 222\): name one"):
        RealSenseCamera(robot.camera, None)


def test_averaged_depth_keeps_each_pixels_valid_readings():
    depths = [np.array([[1.0, 0.0, 0.0]]), np.array([[3.0, 2.0, 0.0]])]
    np.testing.assert_allclose(average_depth(depths), [[2.0, 2.0, 0.0]])
