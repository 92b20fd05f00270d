"""The benchmark scripts import against the package as it is (they are run by hand, so nothing else would notice
an API they use going away); the GPU benchmark's one-shot script runs at a tiny size on the CPU."""

import importlib
import json
import pkgutil
from pathlib import Path

import pytest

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


def test_the_demo_step_benchmark_times_both_learners_at_a_tiny_size(tmp_path):
    from benchmarks.timings import demo_step

    results = json.loads(demo_step.main(["--tiny", "--out", str(tmp_path)]).read_text())["results"]
    for learner in demo_step.LEARNERS:
        assert results[learner]["steps"] == 2 and results[learner]["median_s"] > 0
        assert set(results[learner]["phases_s"]) == {"sample", "forward", "backward", "optimizer"}
    assert results["transporter_over_pac_romannet"] > 0 and results["every_rotation_over_pac_romannet"] > 0
    assert results["pac-romannet-every-rotation"]["train_rotations"] == 0
