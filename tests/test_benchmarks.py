"""The benchmark scripts import against the package as it is (they are run by hand, so nothing else would notice
an API they use going away); the GPU benchmark's one-shot script runs at a tiny size on the CPU."""

import importlib
import json
import pkgutil
from pathlib import Path

import numpy as np
import pytest
import torch

import benchmarks

MODULES = sorted(info.name for info in pkgutil.walk_packages([str(Path(benchmarks.__file__).parent)], "benchmarks.")
                 if not info.ispkg)


def test_every_kind_has_its_scripts():
    assert {name.split(".")[1] for name in MODULES} >= {"timings", "experiments", "diagnostics", "reporting"}


@pytest.mark.parametrize("name", MODULES)
def test_the_benchmark_imports(name):
    try:
        importlib.import_module(name)
    except ModuleNotFoundError as missing:
        if missing.name == "matplotlib":  # the plots' optional extra (pip install -e ".[bench]")
            pytest.skip("matplotlib is not installed")
        raise


def _trial(actions, done=False):
    from romannet.evaluation.records import ActionRecord, TrialRecord
    from romannet.sim.actions import PixelAction

    records = [ActionRecord(PixelAction(primitive, 0, row, col), 0.0, 0.0, 0.0, success, 0.0)
               for primitive, row, col, success in actions]
    return TrialRecord("clutter-removal", "clutter-30", 0, 0, "p", 30, done, not done, False, records, 1.0)


def test_failure_causes_count_exact_and_near_repeats_edge_failures_and_pushes():
    from benchmarks.diagnostics.failure_causes import failure_causes

    failing = _trial([("pick", 10, 10, False), ("pick", 10, 10, False), ("pick", 11, 12, False),
                      ("push", 0, 30, False), ("pick", 20, 20, True), ("pick", 20, 21, False)])
    completed = _trial([("push", 30, 30, True), ("pick", 30, 30, True)], done=True)
    counts = failure_causes([failing, completed], (64, 64), edge=3, radius=3)
    assert (counts["trials"], counts["done"], counts["cutoff"]) == (2, 1, 1)
    assert counts["failed_actions"] == 5
    # the second pick at (10, 10) repeats the first exactly; (11, 12) is near them; the success clears the memory
    assert counts["failed"] == {"repeat": 1, "near_repeat": 2, "at_edge": 1, "explored": 0}
    assert counts["by_primitive"]["push"] == {"actions": 2, "failed": 1, "failed_repeat": 0,
                                              "failed_near_repeat": 0, "failed_at_edge": 1}
    assert (counts["pushes_per_completed_trial"], counts["pushes_per_other_trial"]) == (1.0, 1.0)


def test_the_learners_clear_picks_are_the_pick_diagnostics_clear_class():
    from benchmarks.diagnostics.pick_failures import pick_class, pick_heights
    from romannet.learning.agent import clear_picks
    from romannet.sim.heightmap import MapGrid

    grid = MapGrid(0.007)
    rng = np.random.default_rng(3)
    height = np.zeros(grid.shape, np.float32)
    for _ in range(25):  # a heap of boxes of 2-6 cells a side and 2-8 cm high
        row, col, rows, cols = rng.integers(10, 50, 2).tolist() + rng.integers(2, 7, 2).tolist()
        height[row:row + rows, col:col + cols] = np.maximum(height[row:row + rows, col:col + cols],
                                                            rng.uniform(0.02, 0.08))
    angles = np.arange(8) * np.pi / 8
    clear = clear_picks(height, grid.resolution, angles)
    for row, col, rotation in zip(*(rng.integers(5, 59, 300), rng.integers(5, 59, 300), rng.integers(0, 8, 300)),
                                  strict=True):
        x, y = grid.cell_center(row, col)
        classified = pick_class(pick_heights(height, grid, x, y, angles[rotation]))
        assert clear[rotation, row, col] == (classified == "clear"), (row, col, rotation, classified)


def test_a_probe_records_each_trials_pick_success_and_the_standard_error_of_their_mean():
    from benchmarks.experiments.probes import figures, pick_success_spread

    trials = [_trial([("pick", 0, 0, True), ("pick", 0, 1, False)]), _trial([("pick", 0, 0, True)]),
              _trial([("push", 0, 0, True)])]  # no pick: left out, as the metric leaves it out
    spread = pick_success_spread(trials)
    assert spread["trial_pick_success"] == [0.5, 1.0]
    assert spread["pick_success_standard_error"] == pytest.approx(0.25)  # stdev 0.3536 / sqrt(2)
    assert pick_success_spread(trials[:1])["pick_success_standard_error"] is None
    metrics = {"completion_rate": 1.0, "pick_success_rate": 0.75, "action_efficiency": 0.5, **spread}
    assert figures(metrics) == "100.0 / 75.0 +- 25.0 / 50.0"


def test_the_gpu_benchmark_writes_its_record_at_a_tiny_size_on_the_cpu(tmp_path):
    from benchmarks.timings import gpu

    record = json.loads(gpu.main(["--tiny", "--device", "cpu", "--out", str(tmp_path)]).read_text())
    results = record["results"]
    assert record["benchmark"] == "gpu" and results["device"] == "cpu" and results["size"] == "tiny"
    preset = results["cpu"]
    for part in ("decision", "learning_step"):
        assert set(preset[part]) == set(gpu.PRECISIONS)
        assert all(figures[f"{layout}_s"] > 0 for figures in preset[part].values() for layout in gpu.LAYOUTS)
    assert preset["decision"]["float32"]["max_difference_over_spread"] == 0
    assert preset["anchor"]["ratio"] > 0 and preset["anchor"]["max_abs_difference"] < 1e-4
    for run in preset["iterations"].values():
        assert run["iterations"] == gpu.SIZES["tiny"]["iterations"] and not run["stopped_by_budget"]
        assert 0 < run["physics_share"] < 1 and 0 < run["networks_share"] < 1
    assert set(preset["iterations"]) == set(gpu.ITERATION_PRECISIONS)


def test_the_gpu_benchmark_refuses_a_missing_device_in_one_line(monkeypatch):
    import torch

    from benchmarks.timings import gpu

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(SystemExit, match="^gpu: error: --device cuda: CUDA is not available"):
        gpu.main([])


def test_learning_curves_average_over_seeds_window_by_window_and_skip_missing_values():
    pytest.importorskip("matplotlib")
    from benchmarks.reporting.results_tables import _completion, _mean_curve

    def record(points):
        return {"results": {"curve": [{"start": 100 * i, "end": 100 * (i + 1), **p} for i, p in enumerate(points)]}}

    group = [record([{"rate": 0.2, "trials_ended": 2, "trials_completed": 1}, {"rate": None, "trials_ended": 0,
                                                                              "trials_completed": 0}]),
             record([{"rate": 0.4, "trials_ended": 4, "trials_completed": 4}])]
    x, rates = _mean_curve(group, "rate")
    assert x == [50.0, 150.0] and rates[0] == pytest.approx(0.3) and rates[1] != rates[1]  # NaN: no seed has one
    assert _mean_curve(group, _completion)[1][0] == pytest.approx(0.75)


def test_a_setting_adopted_for_evaluations_only_is_ablated_by_evaluating_the_full_methods_runs_again(tmp_path,
                                                                                                    monkeypatch):
    pytest.importorskip("matplotlib")
    from benchmarks.experiments.paper_results import ABLATION_GOAL, ADOPTED_IN_EVALUATION, experiments
    from benchmarks.reporting import results_tables
    from benchmarks.reporting.results_tables import _ablation, _table_one

    monkeypatch.setattr(results_tables, "DOCS", tmp_path)  # the ablation's plot

    found = {e.name: e for e in experiments()}
    name, settings = next(iter(ADOPTED_IN_EVALUATION.items()))
    turned_back = tuple(flag for setting in settings for flag in ("--set", setting))
    clutter, stacking = found["clutter-s0"].evaluations, found[f"stack{ABLATION_GOAL}-s0"].evaluations
    assert clutter[f"clutter-30-{name}"] == (*clutter["clutter-30"], *turned_back)
    assert stacking[f"stack-{ABLATION_GOAL}-{name}"] == (*stacking[f"stack-{ABLATION_GOAL}"], *turned_back)
    assert not any(e.name.startswith(f"ablation-{name}") for e in experiments()), "no training run of its own"

    def record(evaluations):
        summary = {"completion_rate": 1.0, "action_efficiency": 0.5, "command": "romannet evaluate"}
        return {"date": "2026-12-23", "machine": {"torch_threads": 1, "cores": 2, "cpu": "CPU"}, "results": {
            "seed": 0, "train_command": "romannet train", "iterations": 10, "training_wall_time_s": 60,
            "evaluations": {label: {**summary, "pick_success_rate": rate} for label, rate in evaluations.items()},
            "curve_window": 10, "curve": [{"start": 0, "end": 10, "rate": 0.5, "action_success_rate": 0.5,
                                           "action_efficiency": 0.5, "trials_ended": 1, "trials_completed": 1}]}}

    records = {"clutter-s0": record({"clutter-30": 0.8, f"clutter-30-{name}": 0.6})}
    assert any(row.startswith("| **romannet, CPU preset**, ") and f"`{' '.join(settings)}`" in row and "| 60.0 |" in row
               for row in _table_one(records, {}))
    case = f"stack-{ABLATION_GOAL}"
    records = {f"stack{ABLATION_GOAL}-s0": record({case: 0.9, f"{case}-{name}": 0.7})}
    rows = [row for row in _ablation(records) if row.startswith("| TPG + LAE")]
    assert any("(PAC-RoManNet)" in row and "| 90.0 |" in row for row in rows)
    assert any(f"`{' '.join(settings)}`" in row and "| 70.0 |" in row for row in rows)


def test_a_recorded_experiment_gets_only_the_evaluations_defined_since_and_keeps_the_rest(tmp_path, monkeypatch):
    from benchmarks.experiments import paper_results

    monkeypatch.setattr(paper_results, "RESULTS", tmp_path)
    experiment = paper_results.Experiment("stack4-s0", ("--task", "block-stacking"),
                                          {"stack-4": ("--goal-height", "4"), "stack-4-new": ("--set", "a=1")})
    kept = {"command": "romannet evaluate first", "completion_rate": 0.9}
    experiment.record.write_text(json.dumps({"command": "python first", "date": "2026-12-01", "results": {
        "iterations": 2500, "evaluations": {"stack-4": kept}}}))
    evaluated = []
    monkeypatch.setattr(paper_results, "_evaluate", lambda e, label, arguments: evaluated.append(arguments) or {
        "command": f"romannet evaluate {label}", "completion_rate": 0.5})
    monkeypatch.setattr(paper_results, "checkpoint_iteration", lambda run_dir: 0)
    assert paper_results._state(experiment) == "recorded, lacks stack-4-new"
    with pytest.raises(SystemExit, match="stack-4-new are not recorded, and its trained run is not in"):
        paper_results.run(experiment)
    monkeypatch.setattr(paper_results, "checkpoint_iteration", lambda run_dir: 2500)
    paper_results.run(experiment)
    record = json.loads(experiment.record.read_text())
    assert evaluated == [("--set", "a=1")], "only the missing evaluation ran"
    assert record["results"]["evaluations"] == {"stack-4": kept, "stack-4-new": {
        "command": "romannet evaluate stack-4-new", "completion_rate": 0.5}}
    assert record["command"] == "python first" and record["additions"][0]["evaluations"] == ["stack-4-new"]
    assert paper_results._state(experiment) == "recorded"
    paper_results.run(experiment)
    assert len(evaluated) == 1, "nothing left to add"


def test_the_demo_step_benchmark_times_both_learners_at_a_tiny_size(tmp_path):
    from benchmarks.timings import demo_step

    results = json.loads(demo_step.main(["--tiny", "--out", str(tmp_path)]).read_text())["results"]
    for learner in demo_step.LEARNERS:
        assert results[learner]["steps"] == 2 and results[learner]["median_s"] > 0
        assert set(results[learner]["phases_s"]) == {"sample", "forward", "backward", "optimizer"}
    assert results["transporter_over_pac_romannet"] > 0 and results["every_rotation_over_pac_romannet"] > 0
    assert results["pac-romannet-every-rotation"]["train_rotations"] == 0
    assert results["pac-romannet-bfloat16"]["precision"] == "bfloat16"
    assert results["every_rotation_over_pac_romannet_bfloat16"] > 0
    assert results["pac-romannet-pick-crop"]["place_condition"] == "pick-crop"
    assert results["pac-romannet-pick-crop"]["rotate_pick"]
    assert not results["pac-romannet-pick-crop-yaw0"]["rotate_pick"]
    assert results["pac_romannet_over_pick_crop_yaw0"] > 0
    assert results["transporter-bfloat16"]["precision"] == "bfloat16"
    assert results["pac_romannet_over_pick_crop"] > 0 and results["transporter_over_transporter_bfloat16"] > 0


def _pick_class(height, theta):
    """The class of a pick at cell (32, 32) of a 64 x 64 map of 7 mm cells (the CPU preset's)."""
    from benchmarks.diagnostics.pick_failures import pick_class, pick_heights
    from romannet.sim.heightmap import MapGrid

    grid = MapGrid(0.007)
    return pick_class(pick_heights(height, grid, *grid.cell_center(32, 32), theta))


def test_pick_failures_classify_a_pick_by_the_map_under_the_open_gripper():
    import math

    import numpy as np

    empty = np.zeros((64, 64), np.float32)
    assert _pick_class(empty, 0.0) == "off_object"
    cube = empty.copy()
    cube[29:36, 29:36] = 0.05  # a 0.05 m cube, 7 cells, under the gripper's centre
    assert _pick_class(cube, 0.0) == _pick_class(cube, math.pi / 2) == "clear"
    # a neighbour 7 to 9 cells (0.049 m to 0.063 m) off along the columns (x): under the finger that opens along x
    # at yaw 0, beside the gripper at a quarter turn; and along the rows (y): the other way round
    beside_x, beside_y = cube.copy(), cube.copy()
    beside_x[31:34, 39:42] = 0.05
    beside_y[39:42, 31:34] = 0.05
    assert (_pick_class(beside_x, 0.0), _pick_class(beside_x, math.pi / 2)) == ("blocked", "clear")
    assert (_pick_class(beside_y, 0.0), _pick_class(beside_y, math.pi / 2)) == ("clear", "blocked")
    # over a 0.10 m long block the fingertips close 0.07 m up, above the 0.05 m neighbour
    tall = beside_x.copy()
    tall[29:36, 29:36] = 0.10
    assert _pick_class(tall, 0.0) == "clear"


@pytest.mark.parametrize(("policy", "seed"), [("oracle", 0), ("random", 1)])
def test_pick_failures_replay_an_evaluation_as_recorded(tmp_path, monkeypatch, policy, seed):
    from benchmarks.diagnostics import pick_failures
    from romannet.cli import main
    from romannet.evaluation.records import read_trials

    monkeypatch.chdir(tmp_path)
    assert main(["evaluate", "--task", "clutter-removal", "--objects", "3", "--policy", policy, "--runs", "1",
                 "--seed", str(seed), "--out", "ev", "--json"]) == 0
    actions = read_trials(tmp_path / "ev" / "trials.jsonl")[0].actions
    record = json.loads(pick_failures.main(["clutter3", "ev"], tmp_path).read_text())["results"]
    counts = record["folders"]["ev"]
    assert counts["replay"] == {"actions_recorded": len(actions), "actions_replayed": len(actions),
                                "actions_agreeing": len(actions), "agreement": 1.0, "trials_diverged": []}
    picks = [a for a in actions if a.action.primitive == "pick"]
    classes = counts["classes"].values()
    assert counts["picks"] == sum(c["picks"] for c in classes) == len(picks) and counts["not_executed"] == 0
    assert sum(c["failed"] for c in classes) == sum(not a.success for a in picks)
    targets = counts["clear_targets"]
    assert targets["succeeded"]["picks"] + targets["failed"]["picks"] == counts["classes"]["clear"]["picks"]
    assert sum(shape["picks"] for shape in targets["by_shape"].values()) + targets["succeeded"]["at_the_table"] + \
        targets["failed"]["at_the_table"] == counts["classes"]["clear"]["picks"]
    if policy == "oracle":  # its grasps close across a block's narrow side, at its middle (snapped to the grid)
        lifted = targets["succeeded"]
        assert lifted["picks"] > 0 and lifted["at_the_table"] == lifted["too_wide"] == 0
        assert lifted["median_abs_offset_m"] < 0.007 and lifted["median_width_m"] < 0.078


def test_every_paper_experiment_trains_with_a_configuration_that_loads(tmp_path):
    """A setting the preset refuses stops its run only when the queue reaches it, hours later: load each here."""
    from benchmarks.experiments.paper_results import diagnostics, experiments
    from romannet.cli import _resolve_config, build_parser

    parser = build_parser()
    for experiment in [*experiments(), *diagnostics()]:
        args = parser.parse_args(["train", *experiment.train, "--preset", "cpu", "--out", str(tmp_path / "run")])
        assert _resolve_config(args).task.name == args.task, experiment.name


def test_the_receptive_field_of_two_3x3_convolutions_reaches_two_cells_each_way():
    from benchmarks.diagnostics.receptive_field import reach

    found = reach(lambda: torch.nn.Sequential(torch.nn.Conv2d(1, 1, 3, padding=1), torch.nn.Conv2d(1, 1, 3, padding=1)),
                  1, 16)
    assert found["extent_cells"] == pytest.approx(2 * 2 ** 0.5)
    assert all(radius <= found["extent_cells"] for radius in found["mass_radius_cells"].values())
