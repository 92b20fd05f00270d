import sys

import pytest

from romannet.cli import main
from romannet.config import load_config
from romannet.devices import describe, resolve_device
from romannet.distributed import check_reachable, require_ray
from romannet.errors import RomannetError
from romannet.evaluation.factory import make_env, make_policy
from romannet.evaluation.harness import evaluate, trial_plan
from romannet.evaluation.metrics import summarise
from romannet.evaluation.parallel import evaluate_parallel


def _without_wall_time(records):
    return [{k: v for k, v in r.to_json().items() if k != "wall_time_s"} for r in records]


def test_parallel_workers_give_the_records_and_metrics_of_one_process():
    pytest.importorskip("ray")
    config = load_config("cpu", ["task.name='clutter-removal'", "task.objects=2", "env.rotations=4"])
    plan = trial_plan([None], 4, 11)
    env = make_env(config.task, config.sim, config.env)
    sequential = evaluate(env, make_policy("random", env), "random", plan)
    env.close()
    named = []
    parallel = evaluate_parallel(config, "random", plan, workers=2, on_workers=named.extend)
    assert named == [describe(resolve_device("auto"))] * 2, "each worker names the device it uses"
    assert _without_wall_time(parallel) == _without_wall_time(sequential)
    assert summarise(parallel, "clutter-removal", "random") == summarise(sequential, "clutter-removal", "random")


def test_an_unreachable_address_is_refused_at_once(tmp_path, capsys):
    with pytest.raises(RomannetError, match="cannot reach the Ray cluster at 127.0.0.1:1"):
        check_reachable("127.0.0.1:1")
    with pytest.raises(RomannetError, match="not of the form host:port"):
        check_reachable("nowhere")
    args = ["evaluate", "--task", "block-stacking", "--goal-height", "2", "--policy", "random", "--runs", "1",
            "--ray-address", "127.0.0.1:1", "--out", str(tmp_path / "ev")]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot reach the Ray cluster" in err[0]


def test_without_ray_one_worker_runs_and_more_say_how_to_install(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now fails
    with pytest.raises(RomannetError, match=r"pip install 'romannet\[ray\]'"):
        require_ray(2)
    base = ["evaluate", "--task", "clutter-removal", "--objects", "1", "--policy", "oracle", "--runs", "1",
            "--out", str(tmp_path / "ev")]
    assert main([*base, "--workers", "2"]) == 2
    assert "--workers 2 needs Ray" in capsys.readouterr().err
    assert main([*base, "--workers", "1"]) == 0


def test_an_empty_plan_starts_no_workers(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # starting workers would now fail
    config = load_config("cpu", ["task.name='clutter-removal'", "task.objects=1"])
    assert evaluate_parallel(config, "random", iter(()), workers=2) == []
