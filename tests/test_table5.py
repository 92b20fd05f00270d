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


def test_the_diagnostics_read_a_cells_last_evaluated_checkpoint(tmp_path, monkeypatch):
    monkeypatch.setattr(table5, "OUT", tmp_path)
    with pytest.raises(SystemExit, match="no evaluation of the cell transporter block-insertion 10"):
        table5.last_evaluation_dir("transporter", "block-insertion", 10)
    for iteration in (1000, 2000, 2456):
        table5.evaluation_dir("transporter", "block-insertion", 10, iteration).mkdir(parents=True)
    table5.evaluation_dir("transporter", "block-insertion", 100, 5000).mkdir(parents=True)  # another cell
    assert table5.last_evaluation_dir("transporter", "block-insertion", 10).name == "block-insertion-demos10-it2456"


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
        sections = {"model": {"channels": 12}, "transporter": {"channels": 64},
                    "imitation": {"keep_at": keep_at, "rotate_pick": True}}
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
    assert record["imitation"] == {"keep_at": [1000, 2000, 3000]}, "not the settings the Transporter ignores"
    assert (record["training_wall_time_s"], record["evaluation_wall_time_s"]) == (3700.0, 6.0)
    assert "stopped by the 60-minute cap" in capsys.readouterr().out
    faked.clear()
    table5.run_cell("transporter", "block-insertion", 10, budget, [])
    assert faked == [] and "done" in capsys.readouterr().out, "a recorded cell is not run again"


def test_a_row_of_settings_trains_its_learner_with_them_under_its_own_name(faked, tmp_path):
    budget = table5.Budget(iterations=3000, minutes=60.0, curve_episodes=20)
    table5.run_cell("pac-romannet-pick-crop", "block-insertion", 10, budget, ["model.precision=bfloat16"])
    _, train, *_ = faked
    assert train[train.index("--learner") + 1] == "pac-romannet"
    assert _value(train, "--out") == str(table5.RUNS / "pac-romannet-pick-crop" / "block-insertion-demos10")
    assert train[-8:] == ["--set", "imitation.place_condition=pick-crop", "--set", "imitation.rotate_pick=false",
                          "--set", "model.precision=bfloat16", "--set", "imitation.keep_at=[1000,2000,3000]"], \
        "the row's settings, then the command's"
    record = json.loads(table5.record_path("pac-romannet-pick-crop", "block-insertion", 10).read_text())["results"]
    assert record["learner"] == "pac-romannet-pick-crop" and "model" in record


def test_a_push_task_of_a_row_that_changes_only_the_pick_and_place_is_the_paper_rows_cell(faked, tmp_path, capsys):
    assert table5.cell_row("pac-romannet-pick-crop", "sweeping-piles") == "pac-romannet"
    assert table5.cell_row("pac-romannet-pick-crop", "block-insertion") == "pac-romannet-pick-crop"
    assert table5.cell_row("transporter", "sweeping-piles") == "transporter"
    budget = table5.Budget(iterations=3000, minutes=60.0, curve_episodes=20)
    table5.run_cell("pac-romannet-pick-crop", "sweeping-piles", 10, budget, [])
    train = next(command for command in faked if command[1] == "train-demos")
    assert _value(train, "--out") == str(table5.RUNS / "pac-romannet" / "sweeping-piles-demos10")
    assert "imitation.place_condition=pick-crop" not in train, "the paper row's run"
    assert table5.record_path("pac-romannet", "sweeping-piles", 10).exists()
    assert not table5.record_path("pac-romannet-pick-crop", "sweeping-piles", 10).exists()
    assert "a push task, whose cell is pac-romannet's" in capsys.readouterr().out
    faked.clear()
    table5.run_cell("pac-romannet", "sweeping-piles", 10, budget, [])
    assert faked == [], "run once for both rows"


def _cell(learner, task, demos, reached, stopped, folder):
    """A synthetic record of a cell with a 10,000-iteration, 60-minute budget that reached ``reached``."""
    from benchmarks.common import write

    curve = [{"iteration": i, "episodes": 20, "mean_reward": i / 20000} for i in (1000, 2000) if i < reached]
    curve.append({"iteration": reached, "episodes": 100, "mean_reward": reached / 20000})
    write(f"table5-{learner}-{task}-{demos}", {
        "learner": learner, "task": task, "demos": demos, "curve": curve, "mean_reward": curve[-1]["mean_reward"],
        "budget": {"iterations": 10000, "minutes": 60.0, "iterations_reached": reached, "training_minutes": 60.0,
                   "stopped_by_time": stopped},
        "train_command": f"romannet train-demos --task {task} --learner {learner}",
        "evaluate_commands": ["romannet evaluate --checkpoint 1000", f"romannet evaluate --checkpoint {reached}"]},
        folder)


def test_table_five_has_a_row_per_learner_with_each_cells_budget_and_draws_the_curves(tmp_path, monkeypatch):
    pytest.importorskip("matplotlib")
    from benchmarks.reporting import results_tables

    monkeypatch.setattr(table5, "RESULTS", tmp_path)
    monkeypatch.setattr(results_tables, "DOCS", tmp_path / "docs")
    (tmp_path / "table5-block-insertion-1.json").write_text("{}")  # an earlier 500-iteration record's name: not read
    assert "No cell recorded yet." in results_tables._table_five()
    assert not (tmp_path / "docs").exists(), "no plot without records"
    _cell("pac-romannet", "block-insertion", 1, 10000, False, tmp_path)
    _cell("transporter", "block-insertion", 1, 2500, True, tmp_path)
    _cell("transporter", "block-insertion", 10, 800, True, tmp_path)
    lines = results_tables._table_five()
    rows = [line for line in lines if line.startswith("| block-insertion |")]
    assert rows[2:] == ["| block-insertion | **romannet PAC-RoManNet, ravens-cpu** | 50.0 (10000 it.) | - | - | - |",
                        "| block-insertion | **romannet Transporter, ravens-cpu** | 12.5 (2500 it., 60-min cap) | "
                        "4.0 (800 it., 60-min cap) | - | - |"]
    assert rows[:2] == ["| block-insertion | PAC-RoManNet (paper) | 100 | 100 | 100 | 100 |",
                        "| block-insertion | Transporter (paper) | 100 | 100 | 100 | 100 |"]
    assert sum(line.startswith("| align-box-corner |") for line in lines) == 4, "both learners' rows on every task"
    assert "![Table V learning curves](table5-curves.png)" in lines
    assert (tmp_path / "docs" / "table5-curves.png").stat().st_size > 0
    provenance = [line for line in lines if line.startswith("- Transporter, block-insertion, 1 demos")]
    assert len(provenance) == 1 and "2500 iterations in 60 min, stopped by the 60-minute cap" in provenance[0]
    assert "`romannet evaluate --checkpoint 2500`" in provenance[0], "the last checkpoint's evaluation"
    missing = next(line for line in lines if line.startswith("Not yet recorded at 1 and 10"))
    assert "PAC-RoManNet block-insertion/10" in missing and "Transporter block-insertion/10" not in missing
    _cell("pac-romannet", "sweeping-piles", 10, 5000, True, tmp_path)
    _cell("pac-romannet-pick-crop", "block-insertion", 10, 9000, False, tmp_path)
    lines = results_tables._table_five()
    assert ("| sweeping-piles | **romannet PAC-RoManNet, pick-centred place (ours), ravens-cpu** | - | 25.0 (5000 it., "
            "60-min cap; PAC-RoManNet's: a push task) | - | - |") in lines
    assert sum(line.startswith("- PAC-RoManNet") and "sweeping-piles" in line for line in lines) == 1, "once"


@pytest.mark.parametrize("flag", ["--demo-workers", "--eval-workers"])
def test_workers_without_ray_are_refused_in_one_line_before_any_cell_trains(flag, faked, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError, as where it is not installed
    monkeypatch.setattr(sys, "argv", ["table5", "run", "--tasks", "block-insertion", "--demos", "10", flag, "2"])
    with pytest.raises(SystemExit, match=rf"^{flag} 2 needs Ray: pip install 'romannet\[ray\]'$"):
        table5.main()
    assert faked == [], "nothing recorded, trained or evaluated"
