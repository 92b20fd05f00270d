"""The UR backend's translation of the primitives into ``ur_rtde`` calls, with the RTDE interfaces replaced at
their boundary (tests/robot/conftest.py), and the Robotiq gripper's socket protocol against a stand-in server."""

import math
import socket
import sys
import threading
from dataclasses import replace

import pytest
from scipy.spatial.transform import Rotation

from romannet.errors import RomannetError
from romannet.robot.arm import ArmStopped, Move, ToolPose
from romannet.robot.bench import RobotBench
from romannet.robot.robotiq import RobotiqGripper
from romannet.robot.simulated import SimCamera, SimWorld
from romannet.robot.ur import URArm, ur_pose
from romannet.sim.actions import WorldAction
from romannet.tasks import make_task
from tests.robot.conftest import FakeController, install_fake_ur_rtde


@pytest.fixture
def controller(monkeypatch):
    controller = FakeController()
    install_fake_ur_rtde(monkeypatch, controller)
    return controller


@pytest.fixture
def ur_robot(robot):
    return replace(robot, arm=replace(robot.arm, backend="ur", host="10.0.0.2", tcp=(0.0, 0.0, 0.2, 0.0, 0.0, 0.0)),
                   tool=replace(robot.tool, settle_time=0.0))


def ur_bench(robot, sim):
    """The UR arm beside the simulated camera, which sees a bin-picking scene (the arm moves nothing there)."""
    world = SimWorld(robot, sim, seed=0)
    make_task("bin-picking", objects=2).reset(world.bench)
    return RobotBench(robot, sim.heightmap, SimCamera(world), URArm(robot.arm, robot.tool)), world


def test_a_tool_pose_is_the_top_down_rotation_vector_at_its_yaw():
    assert ur_pose(ToolPose(0.1, 0.5, 0.2, 0.0), 0.0) == pytest.approx([0.1, 0.5, 0.2, math.pi, 0.0, 0.0])
    rotation = ur_pose(ToolPose(0.1, 0.5, 0.2, math.pi / 2), 0.0)[3:]

    matrix = Rotation.from_rotvec(rotation).as_matrix()
    assert matrix[:, 0] == pytest.approx([0.0, 1.0, 0.0], abs=1e-9), "the tool's x axis along the yaw"
    assert matrix[:, 2] == pytest.approx([0.0, 0.0, -1.0], abs=1e-9), "the tool axis down"
    assert ur_pose(ToolPose(0.0, 0.5, 0.2, 0.0), math.pi / 2) == pytest.approx([0.0, 0.5, 0.2, *rotation])


def test_a_suction_pick_becomes_linear_moves_a_guarded_descent_and_tool_io(controller, ur_robot, cpu_sim):
    bench, world = ur_bench(ur_robot, cpu_sim)
    assert ("setTcp", [0.0, 0.0, 0.2, 0.0, 0.0, 0.0]) in controller.calls
    controller.calls.clear()
    outcome = bench.act(WorldAction("pick", -0.11, 0.6, 0.0))
    assert outcome.success and outcome.detail == "holding an item (the vacuum sensor)"
    kinds = [call[0] for call in controller.calls]
    assert kinds[0] == "setToolDigitalOut" and controller.calls[0][1:] == (0, False), "the valve closed first"
    moves = controller.moves_sent()
    above, descent, back, home = moves
    assert above[1][:3] == pytest.approx([-0.11, 0.6, 0.2]) and above[1][3:] == pytest.approx([math.pi, 0, 0])
    assert above[2:] == (1.0, 1.0, False)
    assert descent[1][2] < 0.05 and descent[2:] == (0.25, 1.0, True), "the guarded descent is asynchronous"
    assert controller.calls[kinds.index("toolContact")][1][:3] == pytest.approx([0.0, 0.0, -1.0])
    stop, valve = kinds.index("stopL"), kinds.index("setToolDigitalOut", 1)
    sent = [index for index, kind in enumerate(kinds) if kind == "moveL"]
    assert sent[1] < stop < valve < sent[2], "stopped at the contact, the valve opened, then up"
    assert controller.calls[valve][1:] == (0, True) and back == above
    assert home[1][:3] == pytest.approx([0.0, 0.15, 0.4]) and ("getDigitalInState", 16) in controller.calls
    world.close()


def test_a_protective_stop_mid_move_fails_the_action_and_nothing_more_is_sent(controller, ur_robot, cpu_sim):
    bench, world = ur_bench(ur_robot, cpu_sim)
    controller.stop_at_move = 1
    outcome = bench.act(WorldAction("pick", -0.11, 0.6, 0.0))
    assert not outcome.success and outcome.detail.startswith("the arm stopped: protective stop during the linear "
                                                              "move to (-0.110, 0.600, 0.200) m")
    assert bench.stopped is not None and len(controller.moves_sent()) == 1
    with pytest.raises(RomannetError, match="the arm stopped .*nothing more is sent"):
        bench.act(WorldAction("pick", -0.11, 0.6, 0.0))
    assert len(controller.moves_sent()) == 1
    world.close()


def test_a_lost_connection_and_a_controller_error_stop_the_arm(controller, ur_robot):
    arm = URArm(ur_robot.arm, ur_robot.tool)
    controller.connected = False
    with pytest.raises(ArmStopped, match="lost the connection to the arm at 10.0.0.2 during the linear move"):
        arm.move(Move(ToolPose(0.0, 0.5, 0.2), 0.2, 0.5))
    controller.connected = True

    def broken(*args):
        raise RuntimeError("RTDE control script is not running!")

    arm.control.moveL = broken
    with pytest.raises(ArmStopped, match="the controller failed during the linear move .* not running!"):
        arm.move(Move(ToolPose(0.0, 0.5, 0.2), 0.2, 0.5))
    arm.close()
    assert ("stopScript",) in controller.calls


def test_without_ur_rtde_or_an_address_the_arm_is_refused_in_one_line(monkeypatch, ur_robot):
    with pytest.raises(RomannetError, match="arm.host is not set in robot.toml"):
        URArm(replace(ur_robot.arm, host=""), ur_robot.tool)
    monkeypatch.setitem(sys.modules, "rtde_control", None)
    with pytest.raises(RomannetError, match=r"the UR arm needs ur_rtde: pip install 'romannet\[robot\]'"):
        URArm(ur_robot.arm, ur_robot.tool)


class RobotiqStandIn(threading.Thread):
    """The Robotiq URCap's socket, answering as the gripper does; it closes on an object, or drops the connection
    after ``drop_after`` commands."""

    def __init__(self, drop_after=None):
        super().__init__(daemon=True)
        self.server = socket.create_server(("127.0.0.1", 0))
        self.port = self.server.getsockname()[1]
        self.drop_after, self.commands = drop_after, []
        self.start()

    def run(self):
        connection, _ = self.server.accept()
        state = {"STA": 0, "PRE": 0, "OBJ": 3}
        with connection, connection.makefile("r") as lines:
            for line in lines:
                self.commands.append(line.strip())
                if self.drop_after is not None and len(self.commands) > self.drop_after:
                    return
                words = line.split()
                if words[0] == "SET":
                    values = dict(zip(words[1::2], map(int, words[2::2]), strict=True))
                    if values.get("ACT") == 1:
                        state["STA"] = 3
                    if "POS" in values:
                        state["PRE"], state["OBJ"] = values["POS"], 2 if values["POS"] == 255 else 3
                    connection.sendall(b"ack\n")
                else:
                    connection.sendall(f"{words[1]} {state[words[1]]}\n".encode())


def test_the_robotiq_gripper_closes_on_an_object_and_a_dropped_socket_stops_the_arm():
    stand_in = RobotiqStandIn()
    gripper = RobotiqGripper("127.0.0.1", stand_in.port, speed=255, force=100)
    gripper.close_jaws()
    assert gripper.holding()
    gripper.open_jaws()
    assert not gripper.holding()
    assert stand_in.commands[:3] == ["SET ACT 1", "GET STA", "SET SPE 255 FOR 100"]
    assert "SET POS 255 GTO 1" in stand_in.commands
    gripper.disconnect()
    dropping = RobotiqStandIn(drop_after=4)
    gripper = RobotiqGripper("127.0.0.1", dropping.port, speed=255, force=100)
    with pytest.raises(ArmStopped, match="lost the connection to the gripper"):
        gripper.close_jaws()
    gripper.disconnect()
    closed = socket.create_server(("127.0.0.1", 0))
    port = closed.getsockname()[1]
    closed.close()
    with pytest.raises(RomannetError, match="cannot reach the gripper's URCap socket"):
        RobotiqGripper("127.0.0.1", port, speed=255, force=100, timeout=0.5)
