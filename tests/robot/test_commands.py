"""``romannet robot ...`` end to end on the simulated arm and camera, through the code the real backends use."""

import json

import pytest

from romannet.cli import main
from romannet.robot import simulated
from tests.robot.conftest import FAST_TOML

TINY = ["--set", "model.channels=4", "--set", "env.rotations=4", "--set", "learning.checkpoint_every=2"]


@pytest.fixture
def toml(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text(FAST_TOML)
    return path


def rows(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_robot_run_acts_on_the_simulated_arm_and_camera(tmp_path, toml):
    out = tmp_path / "run"
    assert main(["robot", "run", "--config", str(toml), "--arm", "sim", "--camera", "sim", "--objects", "2",
                 "--policy", "random", "--out", str(out)]) == 0
    actions = rows(out / "actions.jsonl")
    assert actions and {"trial", "step", "primitive", "X", "P", "outcome"} <= set(actions[0])
    assert all(row["primitive"] == "pick" or row["primitive"] == "place" for row in actions)
    assert len(list((out / "frames").iterdir())) == len(actions)
    assert json.loads((out / "config.json").read_text())["task"]["name"] == "bin-picking"


def test_robot_train_stops_on_a_protective_stop_with_a_checkpoint_and_resumes(tmp_path, toml, capsys):
    out = tmp_path / "train"
    toml.write_text(FAST_TOML + "[sim]\nprotective_stop_after = 10\n")  # start home, then 4 moves an action
    train = ["robot", "train", "--config", str(toml), "--arm", "sim", "--camera", "sim", "--iterations", "5",
             "--out", str(out)]
    assert main([*train, "--objects", "2", *TINY]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("romannet: error")]
    assert len(err) == 1 and "the arm stopped at iteration 3 (protective stop during the linear move" in err[0]
    assert "continue with --resume" in err[0]
    log = rows(out / "log.jsonl")
    assert [row["iteration"] for row in log] == [0, 1, 2] and log[-1]["X"] is False
    assert (out / "checkpoints" / "latest").read_text().strip() == "ckpt-00000003"
    toml.write_text(FAST_TOML)  # the stop cleared
    assert main([*train, "--resume"]) == 0
    assert [row["iteration"] for row in rows(out / "log.jsonl")] == [0, 1, 2, 3, 4]
    assert "finished at iteration 5 of 5" in capsys.readouterr().out
    # the run is a training run as any: its greedy policy decides on the robot (a dry run moves nothing)
    assert main(["robot", "run", "--config", str(toml), "--camera", "sim", "--policy", str(out), "--dry-run",
                 "--out", str(tmp_path / "greedy")]) == 0
    assert len(rows(tmp_path / "greedy" / "actions.jsonl")) == 1


def test_a_recorded_session_is_dry_run_without_an_arm(tmp_path, toml, monkeypatch):
    session = tmp_path / "session"
    assert main(["robot", "record", "--config", str(toml), "--camera", "sim", "--frames", "2", "--objects", "2",
                 "--out", str(session)]) == 0
    assert sorted(path.name for path in session.iterdir())[:2] == ["000000-color.png", "000000-depth.npy"]

    def no_arm(*args, **kwargs):
        raise AssertionError("a dry run connects no arm")

    monkeypatch.setattr(simulated.SimArm, "__init__", no_arm)
    out = tmp_path / "dry"
    assert main(["robot", "run", "--config", str(toml), "--camera", "recorded", "--session", str(session),
                 "--dry-run", "--policy", "random", "--out", str(out)]) == 0
    decisions = rows(out / "actions.jsonl")
    assert [row["decision"] for row in decisions] == [0, 1] and decisions[0]["primitive"] == "pick"
    assert len(list((out / "frames").iterdir())) == 2


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "--arm", "sim", "--camera", "realsense", "--policy", "random"], "use both or neither"),
        (["run", "--camera", "recorded", "--policy", "random"], "it needs --dry-run"),
        (["run", "--policy", "oracle"], "reads the simulator's state"),
        (["run", "--steps", "2", "--policy", "random"], "--steps is for --dry-run"),
        (["run", "--camera", "recorded", "--dry-run", "--policy", "random"], "needs --session DIR"),
        (["train", "--resume"], "no checkpoint"),
        (["calibrate"], "give --out FILE"),
        (["run", "--camera", "realsense", "--dry-run", "--policy", "random"], "names no camera.calibration"),
        (["train", "--iterations", "0"], "--iterations must be >= 1"),
    ],
)
def test_robot_commands_refuse_bad_input_in_one_line(tmp_path, capsys, toml, args, message):
    out = ["--out", str(tmp_path / "out")] if args[0] != "calibrate" else []
    assert main(["robot", *args, "--config", str(toml), *out]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_every_robot_option_says_its_default():
    import argparse

    from romannet.cli import build_parser

    def choices(parser):
        return next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices

    robot = choices(build_parser())["robot"]
    missing = [f"robot {name} {action.option_strings[0]}" for name, parser in choices(robot).items()
               for action in parser._actions
               if action.option_strings and not action.required and action.dest != "help"
               and "default" not in (action.help or "")]
    assert missing == []
