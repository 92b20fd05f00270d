import json

import pytest

from romannet.cli import main

TINY = ["--set", "model.channels=4", "--set", "env.rotations=4", "--set", "learning.checkpoint_every=2"]


def test_train_resume_evaluate_and_show_a_run(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["train", "--task", "block-stacking", "--goal-height", "2", "--iterations", "3", "--out", str(out), *TINY]
    assert main(args) == 0
    config = json.loads((out / "config.json").read_text())
    assert config["model"]["channels"] == 4 and config["learning"]["method"] == "pac-romannet"
    assert config["task"] == {"name": "block-stacking", "objects": 10, "goal_height": 2, "cases": ""}
    assert len((out / "log.jsonl").read_text().splitlines()) == 3
    assert (out / "checkpoints" / "latest").exists() and any((out / "tensorboard").iterdir())
    assert main(args) == 2
    assert "already holds a training run" in capsys.readouterr().err
    assert main(["train", "--task", "block-stacking", "--iterations", "5", "--out", str(out), "--resume"]) == 0
    assert len((out / "log.jsonl").read_text().splitlines()) == 5
    capsys.readouterr()
    assert main(["evaluate", "--task", "block-stacking", "--goal-height", "2", "--policy", str(out), "--runs", "1",
                 "--out", str(tmp_path / "ev"), "--json"]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics["policy"] == "run" and metrics["runs"] == 1
    assert main(["show", "--task", "block-stacking", "--goal-height", "2", "--policy", str(out),
                 "--out", str(tmp_path / "e.gif")]) == 0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--resume"], "no checkpoint"),
        (["--iterations", "0"], "--iterations must be >= 1"),
        (["--set", "learning.method='best'"], "is not one of"),
        (["--set", "learning.tpg.sigma_y_m=-1"], "sigma_y_m and anisotropy must be > 0"),
    ],
)
def test_train_refuses_bad_input_in_one_line(tmp_path, capsys, args, message):
    assert main(["train", "--task", "block-stacking", "--out", str(tmp_path / "r"), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_a_corrupt_checkpoint_is_refused_and_kept(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--task", "block-stacking", "--goal-height", "2", "--iterations", "2", "--out", str(out),
                 *TINY]) == 0
    latest = (out / "checkpoints" / "latest").read_text().strip()
    weights = out / "checkpoints" / latest / "model.safetensors"
    data = bytearray(weights.read_bytes())
    data[-1] ^= 0xFF
    weights.write_bytes(bytes(data))
    capsys.readouterr()
    assert main(["train", "--task", "block-stacking", "--iterations", "4", "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "corrupt" in err[0]
    assert weights.exists(), "nothing saved before is lost"
