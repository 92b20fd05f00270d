import json

import pytest

from romannet.cli import main
from romannet.config import load_config
from romannet.errors import RomannetError
from romannet.evaluation import pretrained
from romannet.evaluation.factory import make_env

TINY = ["--set", "model.channels=4", "--set", "env.rotations=4"]


@pytest.fixture
def shipped(tmp_path, monkeypatch):
    """A tiny finished run exported into a stand-in for the package's pretrained folder."""
    run = tmp_path / "run"
    assert main(["train", "--task", "block-stacking", "--goal-height", "2", "--iterations", "2", "--preset", "cpu",
                 "--out", str(run), *TINY]) == 0
    root = tmp_path / "pretrained"
    monkeypatch.setattr(pretrained, "pretrained_root", lambda: root)
    pretrained.export_pretrained(run, root / "tiny")
    return run, root / "tiny"


def test_exported_policy_acts_like_the_run(shipped):
    run, folder = shipped
    assert sorted(p.name for p in folder.iterdir()) == ["config.json", "model.safetensors"]
    assert pretrained.available() == ["tiny"]
    config = load_config(str(folder / "config.json"))
    env = make_env(config.task, config.sim, config.env)
    from romannet.evaluation.policies import GreedyPolicy

    shipped_policy, run_policy = pretrained.load_pretrained("pretrained:tiny", env), GreedyPolicy.from_run(run, env)
    observation, info = env.reset(seed=4)
    for policy in (shipped_policy, run_policy):
        policy.reset(4)
    assert shipped_policy.act(observation, info) == run_policy.act(observation, info)
    env.close()


def test_unknown_or_broken_pretrained_policies_are_refused(shipped):
    _, folder = shipped
    with pytest.raises(RomannetError, match="no pretrained policy 'nope'; shipped: tiny"):
        pretrained.pretrained_dir("pretrained:nope")
    config = load_config(str(folder / "config.json"))
    env = make_env(config.task, config.sim, config.env)
    saved = json.loads((folder / "config.json").read_text())
    wider = {**saved, "model": {**saved["model"], "channels": 8}}
    (folder / "config.json").write_text(json.dumps(wider))
    with pytest.raises(RomannetError, match="does not fit the model its config.json describes: .* has shape"):
        pretrained.load_pretrained("pretrained:tiny", env)
    (folder / "config.json").write_text(json.dumps(saved))
    (folder / "model.safetensors").write_bytes(b"not weights")
    with pytest.raises(RomannetError, match="does not load"):
        pretrained.load_pretrained("pretrained:tiny", env)
    saved = json.loads((folder / "config.json").read_text())
    env.close()
    assert saved["model"]["channels"] == 4


def test_evaluate_a_pretrained_policy_from_the_command_line(shipped, tmp_path, capsys):
    capsys.readouterr()
    assert main(["evaluate", "--task", "block-stacking", "--policy", "pretrained:tiny", "--runs", "1",
                 "--out", str(tmp_path / "ev"), "--json"]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics["policy"] == "pretrained-tiny" and metrics["runs"] == 1
    saved = json.loads((tmp_path / "ev" / "config.json").read_text())
    assert saved["model"]["channels"] == 4 and saved["env"]["rotations"] == 4  # the policy's own settings
    assert main(["evaluate", "--task", "block-stacking", "--policy", "pretrained:nope", "--runs", "1"]) == 2
    assert "no pretrained policy 'nope'" in capsys.readouterr().err


def test_the_shipped_block_stacking_policy_loads_and_acts():
    assert "block-stacking" in pretrained.available()
    folder = pretrained.pretrained_dir("pretrained:block-stacking")
    assert (folder / "model.safetensors").stat().st_size < 10 * 2**20
    config = load_config(str(folder / "config.json"))
    env = make_env(config.task, config.sim, config.env)
    policy = pretrained.load_pretrained("pretrained:block-stacking", env)
    observation, info = env.reset(seed=0)
    policy.reset(0)
    action = policy.act(observation, info)
    assert env.action_space.contains(action.to_array()) and action.primitive == "pick", "a pick first: nothing is held"
    env.close()


def test_an_export_with_the_runs_record_writes_its_model_card(shipped, tmp_path, capsys):
    run, folder = shipped
    assert main(["info", "pretrained:tiny"]) == 2
    assert "pretrained:tiny has no model card" in capsys.readouterr().err
    record = tmp_path / "paper-tiny-s0.json"
    summary = {"task": "block-stacking", "runs": 1, "completion_rate": 0.5, "pick_success_rate": 0.25,
               "action_efficiency": 0.75, "cases_fully_completed": "0/1", "command": "romannet evaluate ..."}
    record.write_text(json.dumps({"date": "2026-12-18", "machine": {"cpu": "a CPU", "cores": 2}, "results": {
        "experiment": "tiny-s0", "seed": 0, "iterations": 2, "train_command": "romannet train --iterations 2",
        "training_wall_time_s": 1.5, "evaluations": {"stack-2": summary}}}))
    pretrained.export_pretrained(run, folder, record)
    card = pretrained.read_card("pretrained:tiny")
    assert card["task"] == {"name": "block-stacking", "goal_height": 2} and card["licence"] == "MIT"
    assert card["metrics"]["stack-2"] == summary and card["record"] == "benchmarks/results/paper-tiny-s0.json"
    assert main(["info", "pretrained:tiny"]) == 0
    assert "stack-2: 1 trials, completion 50.0%, pick success 25.0%" in capsys.readouterr().out
    record.write_text("{}")
    with pytest.raises(RomannetError, match="not a training run's benchmark record"):
        pretrained.export_pretrained(run, folder, record)
