"""Table V's experiment (benchmarks.experiments.table5) with its training and evaluations faked, and its report
(benchmarks.reporting.results_tables) from synthetic records."""

import json
import sys
from pathlib import Path

import pytest
import torch

from benchmarks.common import timed_training
from benchmarks.experiments import table5
from romannet.learning.checkpoint import Checkpoint, save_checkpoint


def _save(run_dir, iteration, keep_at=(), training_s=0.0, timed_out=False):
    """A checkpoint of a tiny model at ``iteration`` whose state says the run's time."""
    save_checkpoint(run_dir, Checkpoint(iteration, {"w": torch.zeros(1)}, {}, {},
                                        {"training_s": training_s, "timed_out": timed_out}, torch.get_rng_state()),
                    keep_at=keep_at)


#: A training command that stops at iteration 5 of its 10, at its time limit or not (its first argument).
_STOPPING = """
import sys
from pathlib import Path
sys.path.insert(0, sys.argv[1])
from tests.test_table5 import _save
_save(Path(sys.argv[2]), 5, training_s=60.0, timed_out=sys.argv[3] == "timed-out")
"""


@pytest.mark.parametrize("stop", ["timed-out", "crashed"])
def test_a_run_stopped_at_its_time_limit_counts_as_trained_and_one_stopped_otherwise_does_not(stop, tmp_path):
    command = [sys.executable, "-c", _STOPPING, str(Path(__file__).parents[1]), str(tmp_path / "run"), stop]
    if stop == "timed-out":
        assert timed_training(command, tmp_path / "run", 10) > 0
    else:
        with pytest.raises(RuntimeError, match="training stopped before 10 iterations"):
            timed_training(command, tmp_path / "run", 10)


def test_the_curve_keeps_its_points_within_the_budget_and_evaluates_those_before_the_stop():
    assert table5.curve_checkpoints(10000) == [1000, 2000, 5000, 10000]
    assert table5.curve_checkpoints(3000) == [1000, 2000, 3000]
    assert table5.curve_checkpoints(500) == [500]
    assert table5.evaluated_checkpoints([1000, 2000, 5000, 10000], 10000) == [1000, 2000, 5000, 10000]
    assert table5.evaluated_checkpoints([1000, 2000, 5000, 10000], 3456) == [1000, 2000, 3456]
    assert table5.evaluated_checkpoints([1000, 2000], 700) == [700]


def _value(command, flag):
    return command[command.index(flag) + 1]


@pytest.fixture
def faked(tmp_path, monkeypatch):
    """table5 in ``tmp_path`` (its records in tmp_path/results), its training faked by a run that stops at
    iteration 2500 on a 60-minute cap, its commands listed in ``calls``; each evaluation's mean reward is its
    checkpoint's iteration / 10,000."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(table5, "RESULTS", tmp_path / "results")
    calls = []

    def train(command, run_dir, iterations):
        calls.append(command)
        keep_at = json.loads(command[-1].removeprefix("imitation.keep_at="))  # the last --set, the curve's
        for point in [p for p in keep_at if p < 2500] + [2500]:
            _save(run_dir, point, keep_at, training_s=3600.0 * point / 2500, timed_out=point == 2500)
        sections = {"model": {"channels": 12}, "transporter": {"channels": 64}, "imitation": {"keep_at": keep_at}}
        (run_dir / "config.json").write_text(json.dumps(sections))
        return 3700.0

    def timed(command, capture=False):
        calls.append(command)
        if command[1] != "evaluate":
            return 1.0, ""
        iteration, runs = int(_value(command, "--checkpoint")), int(_value(command, "--runs"))
        return 2.0, json.dumps({"checkpoint": iteration, "runs": runs, "mean_reward": iteration / 10000,
                                "success_rate": 0.0})

    monkeypatch.setattr(table5, "timed_training", train)
    monkeypatch.setattr(table5, "_timed", timed)
    return calls


def test_a_cell_keeps_its_curve_evaluates_each_point_and_records_its_budget(faked, tmp_path, capsys):
    budget = table5.Budget(iterations=3000, minutes=60.0, curve_episodes=20)
    table5.run_cell("transporter", "block-insertion", 10, budget, ["model.precision=bfloat16"])
    demos, train, *evaluations = faked
    assert demos[:2] == ["romannet", "demos"]
    assert train[train.index("--learner") + 1] == "transporter" and _value(train, "--out") == str(
        table5.RUNS / "transporter" / "block-insertion-demos10")
    assert (_value(train, "--iterations"), _value(train, "--minutes")) == ("3000", "60")
    assert train[-4:] == ["--set", "model.precision=bfloat16", "--set", "imitation.keep_at=[1000,2000,3000]"]
    assert [(_value(e, "--checkpoint"), _value(e, "--runs"), _value(e, "--out")) for e in evaluations] == [
        (str(point), str(runs), str(table5.OUT / "transporter" / f"block-insertion-demos10-it{point}"))
        for point, runs in ((1000, 20), (2000, 20), (2500, 100))]
    assert all(_value(e, "--seed") == "1" and _value(e, "--seed-step") == "2" and _value(e, "--split") == "test"
               for e in evaluations)
    record = json.loads(table5.record_path("transporter", "block-insertion", 10).read_text())["results"]
    assert record["budget"] == {"iterations": 3000, "minutes": 60.0, "iterations_reached": 2500,
                                "training_minutes": 60.0, "stopped_by_time": True}
    assert record["curve"] == [{"iteration": 1000, "episodes": 20, "mean_reward": 0.1},
                               {"iteration": 2000, "episodes": 20, "mean_reward": 0.2},
                               {"iteration": 2500, "episodes": 100, "mean_reward": 0.25}]
    assert record["mean_reward"] == 0.25, "the last checkpoint's, on 100 episodes"
    assert record["transporter"] == {"channels": 64} and "model" not in record, "the learner's own networks"
    assert (record["training_wall_time_s"], record["evaluation_wall_time_s"]) == (3700.0, 6.0)
    assert "stopped by the 60-minute cap" in capsys.readouterr().out
    faked.clear()
    table5.run_cell("transporter", "block-insertion", 10, budget, [])
    assert faked == [] and "done" in capsys.readouterr().out, "a recorded cell is not run again"
