import math
from dataclasses import replace
from pathlib import Path

import pytest

from romannet.errors import RomannetError
from romannet.robot.arm import Move, ToolPose
from romannet.robot.bench import RobotBench
from romannet.robot.config import ArmConfig, EnvelopeConfig, RobotConfig, load_robot_config
from romannet.robot.safety import UnsafeTarget, check_move
from romannet.robot.simulated import SimArm, SimCamera, SimWorld
from romannet.sim.actions import WorldAction

ENVELOPE = EnvelopeConfig(x=(-0.4, 0.4), y=(0.1, 0.9), floor=0.004, top=0.6, max_speed=0.5, max_acceleration=1.0)


@pytest.mark.parametrize(
    ("move", "message"),
    [
        (Move(ToolPose(0.5, 0.5, 0.2), 0.2, 0.5), "x = 0.500 m, outside the envelope's x range"),
        (Move(ToolPose(0.0, 0.05, 0.2), 0.2, 0.5), "y = 0.050 m, outside the envelope's y range"),
        (Move(ToolPose(0.0, 0.5, 0.001), 0.2, 0.5), "below the envelope's floor (0.004 m)"),
        (Move(ToolPose(0.0, 0.5, 0.7), 0.2, 0.5), "above the envelope's top (0.6 m)"),
        (Move(ToolPose(0.0, 0.5, 0.2), 0.8, 0.5), "the speed 0.8 m/s"),
        (Move(ToolPose(0.0, 0.5, 0.2), 0.0, 0.5), "the speed 0.0 m/s"),
        (Move(ToolPose(0.0, 0.5, 0.2), 0.2, 2.0), "the acceleration 2.0 m/s^2"),
        (Move(ToolPose(math.nan, 0.5, 0.2), 0.2, 0.5), "is not finite"),
    ],
)
def test_the_envelope_refuses_each_kind_of_bad_target_in_one_line(move, message):
    with pytest.raises(UnsafeTarget, match="^refused: ") as refusal:
        check_move(ENVELOPE, move)
    assert message in str(refusal.value) and "\n" not in str(refusal.value)
    check_move(ENVELOPE, Move(ToolPose(0.0, 0.5, 0.2), 0.2, 0.5))


class RecordingArm:
    """The simulated arm, every command it receives recorded."""

    def __init__(self, arm):
        self.arm, self.calls = arm, []

    def __getattr__(self, name):
        method = getattr(self.arm, name)

        def record(*args):
            self.calls.append((name, *args))
            return method(*args)

        return record


def bench_of(robot, sim, stage=None):
    world = SimWorld(robot, sim, seed=0)
    if stage is not None:
        stage(world)
    arm = RecordingArm(SimArm(world, robot))
    return RobotBench(robot, sim.heightmap, SimCamera(world), arm), arm, world


def test_a_plan_that_leaves_the_envelope_fails_and_nothing_reaches_the_arm(robot, cpu_sim):
    tight = replace(robot, envelope=replace(robot.envelope, x=robot.workspace.x))
    bench, arm, world = bench_of(tight, cpu_sim)
    outcome = bench.act(WorldAction("push", -0.2, 0.6, math.pi))  # its 10 cm would end beyond x = -0.224
    assert not outcome.success and outcome.detail.startswith("refused: ") and "outside the envelope's x range" in (
        outcome.detail)
    assert arm.calls == [] and bench.stopped is None
    world.close()


def test_a_target_above_the_envelope_is_refused_before_the_first_move(robot, cpu_sim):
    low = replace(robot, arm=replace(robot.arm, home=(0.0, 0.15, 0.09), travel_height=0.05),
                  envelope=replace(robot.envelope, top=0.1))

    def tall_block(world):
        world.bench.scene.spawn("long-block", (0.0, 0.0, 0.0))  # 0.10 m tall at the workspace's centre
        world.bench.scene.settle()

    bench, arm, world = bench_of(low, cpu_sim, tall_block)
    outcome = bench.act(WorldAction("pick", 0.0, 0.6, 0.0))
    assert not outcome.success and "above the envelope's top (0.1 m)" in outcome.detail
    assert arm.calls == []
    assert bench.act(WorldAction("pick", 0.15, 0.45, 0.0)).detail == "nothing held after lifting", "far from it"
    assert arm.calls[0][0] == "release" and any(call[0] == "move" for call in arm.calls)
    world.close()


def test_a_robot_toml_is_refused_in_one_line_naming_the_file_and_the_key(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text("[arm]\nhots = '10.0.0.2'\n")
    with pytest.raises(RomannetError, match=r"robot.toml: unknown config key 'arm.hots'"):
        load_robot_config(path)
    path.write_text("[envelope]\nx = [-0.1, 0.1]\n")
    with pytest.raises(RomannetError, match="the workspace .* must lie inside the envelope"):
        load_robot_config(path)
    path.write_text("[arm]\nspeed = 2.0\n")
    with pytest.raises(RomannetError, match="arm.speed and arm.approach_speed must be at most envelope.max_speed"):
        load_robot_config(path)
    path.write_text("[arm]\nhome = [0.0, 0.15, 0.9]\n")
    with pytest.raises(RomannetError, match=r"arm.home \[0.0, 0.15, 0.9\] m must lie inside the envelope"):
        load_robot_config(path)
    path.write_text("[camera]\ncalibration = 'calibration.json'\n")
    assert load_robot_config(path).camera.calibration == str(tmp_path / "calibration.json")
    assert RobotConfig(arm=ArmConfig(speed=0.5)).arm.speed == 0.5


def test_the_readmes_robot_toml_loads(tmp_path):
    readme = (Path(__file__).parents[2] / "README.md").read_text()
    section = readme[readme.index("## The real robot"):]
    block = section[section.index("```toml\n") + len("```toml\n"):]
    path = tmp_path / "robot.toml"
    path.write_text(block[:block.index("```")])
    robot = load_robot_config(path)
    assert robot.arm.backend == "ur" and robot.camera.backend == "realsense" and robot.table_z == -0.05
    assert robot.camera.calibration == str(tmp_path / "calibration.json")
