import json

from romannet.cli import main
from romannet.learning.checkpoint import checkpoint_iteration, checkpoint_iterations
from romannet.learning.runs import run_time

TASK = ["--task", "block-stacking", "--goal-height", "2", "--set", "env.rotations=4"]
TINY = ["--set", "model.channels=4", "--set", "imitation.checkpoint_every=2"]


def test_record_train_resume_and_evaluate_a_demonstration_run(tmp_path, capsys):
    data, out = tmp_path / "demos", tmp_path / "run"
    assert main(["demos", *TASK, "--episodes", "2", "--out", str(data)]) == 0
    index = json.loads((data / "index.json").read_text())
    assert [e["seed"] for e in index["episodes"]] == [0, 2] and index["rotations"] == 4
    recorded = json.loads((data / "config.json").read_text())
    assert recorded["env"]["rotations"] == 4 and recorded["provenance"][0]["command"].startswith("romannet demos")
    train = ["train-demos", *TASK, *TINY, "--demos", "2", "--data", str(data), "--iterations", "3", "--out", str(out)]
    assert main(train) == 0
    config = json.loads((out / "config.json").read_text())
    assert config["learner"] == "demonstrations" and config["imitation"]["data"] == str(data)
    assert config["imitation"]["learning_rate"] == 1e-4 and config["imitation"]["batch_size"] == 1
    assert len((out / "log.jsonl").read_text().splitlines()) == 3
    assert (out / "checkpoints" / "latest").exists() and any((out / "tensorboard").iterdir())
    assert main(train) == 2
    assert "already holds a training run" in capsys.readouterr().err
    saved = (out / "config.json").read_bytes()
    resume = ["train-demos", *TASK, "--iterations", "5", "--out", str(out), "--resume"]
    assert main([*resume, "--set", "model.channels=8"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "was saved for a different model" in err[0]
    assert (out / "config.json").read_bytes() == saved, "the refused resume wrote nothing"
    assert main(resume) == 0
    assert len((out / "log.jsonl").read_text().splitlines()) == 5
    capsys.readouterr()
    assert main(["evaluate", "--task", "block-stacking", "--goal-height", "2", "--policy", str(out), "--runs", "1",
                 "--seed", "1", "--out", str(tmp_path / "ev"), "--json"]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics["policy"] == "run" and metrics["runs"] == 1
    trials = [json.loads(line) for line in (tmp_path / "ev" / "trials.jsonl").read_text().splitlines()]
    primitives = [action["primitive"] for action in trials[0]["actions"]]
    assert primitives[0] == "pick" and "push" not in primitives, "the pick network, then place when holding"


def test_train_demos_refuses_bad_data_in_one_line(tmp_path, capsys):
    data = tmp_path / "demos"
    assert main(["demos", *TASK, "--episodes", "1", "--out", str(data)]) == 0
    cases = [
        (["--demos", "3"], "holds 1 demonstrations, fewer than the 3"),
        (["--demos", "1", "--set", "env.rotations=8"], "recorded with env.rotations=4, this run has 8"),
        (["--demos", "1", "--data", str(tmp_path / "none")], "holds no demonstrations"),
        (["--demos", "0"], "demos must be >= 1"),
    ]
    for extra, message in cases:
        capsys.readouterr()
        assert main(["train-demos", *TASK, "--data", str(data), "--out", str(tmp_path / "r"), *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], (extra, err)
    (data / "episode-000000.safetensors").write_bytes(b"broken")
    assert main(["train-demos", *TASK, "--data", str(data), "--demos", "1", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "episode-000000.safetensors is truncated or corrupt" in err[0]
    assert not (tmp_path / "r").exists(), "nothing written for a run that cannot start"


def test_demos_and_train_demos_refuse_a_folder_in_use(tmp_path, capsys, hold_lock):
    data = tmp_path / "demos"
    assert main(["demos", *TASK, "--episodes", "1", "--out", str(data)]) == 0
    holder = hold_lock(data, "romannet demos --out demos")
    capsys.readouterr()
    assert main(["demos", *TASK, "--episodes", "2", "--out", str(data)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"in use by process {holder.pid}" in err[0] and "(romannet demos --out demos)" in err[0]
    assert len(json.loads((data / "index.json").read_text())["episodes"]) == 1
    holder.kill()
    holder.wait()
    holder = hold_lock(tmp_path / "run", "romannet train-demos --out run")
    assert main(["train-demos", *TASK, *TINY, "--demos", "1", "--data", str(data), "--out", str(tmp_path / "run")]) == 2
    assert f"in use by process {holder.pid}" in capsys.readouterr().err
    assert main(["train-demos", *TASK, *TINY, "--demos", "1", "--data", str(data), "--out", str(data)]) == 2
    assert "holds demonstrations (index.json), not a training run" in capsys.readouterr().err


def test_train_demos_with_the_transporter_learner_and_evaluate_it(tmp_path, capsys):
    data, out = tmp_path / "demos", tmp_path / "run"
    assert main(["demos", *TASK, "--episodes", "1", "--out", str(data)]) == 0
    tiny = ["--set", "transporter.channels=2", "--set", "transporter.crop_px=5"]
    train = ["train-demos", *TASK, *tiny, "--learner", "transporter", "--demos", "1", "--data", str(data),
             "--iterations", "2", "--out", str(out)]
    assert main(train) == 0
    config = json.loads((out / "config.json").read_text())
    assert config["imitation"]["learner"] == "transporter" and config["transporter"]["crop_px"] == 5
    assert len((out / "log.jsonl").read_text().splitlines()) == 2
    assert main(["train-demos", *TASK, "--iterations", "3", "--out", str(out), "--resume"]) == 0
    assert len((out / "log.jsonl").read_text().splitlines()) == 3
    capsys.readouterr()
    assert main(["evaluate", "--task", "block-stacking", "--goal-height", "2", "--policy", str(out), "--runs", "1",
                 "--seed", "1", "--out", str(tmp_path / "ev"), "--json"]) == 0
    trials = [json.loads(line) for line in (tmp_path / "ev" / "trials.jsonl").read_text().splitlines()]
    assert trials[0]["actions"][0]["primitive"] == "pick" and trials[0]["actions"][0]["rotation"] == 0


def test_a_time_limit_stops_a_run_which_resumes_and_each_kept_checkpoint_evaluates_apart(tmp_path, capsys):
    data, out = tmp_path / "demos", tmp_path / "run"
    assert main(["demos", *TASK, "--episodes", "1", "--out", str(data)]) == 0
    train = ["train-demos", *TASK, *TINY, "--demos", "1", "--data", str(data), "--iterations", "4", "--out", str(out),
             "--set", "imitation.keep_at=[1]"]
    capsys.readouterr()
    assert main([*train, "--minutes", "0"]) == 2
    assert capsys.readouterr().err.strip() == "romannet: error: --minutes must be > 0, got 0"
    assert main([*train, "--minutes", "1e-9"]) == 0  # any iteration takes longer
    assert "stopped at the time limit (1e-09 min of training" in capsys.readouterr().out
    assert checkpoint_iteration(out) == 1 and run_time(out)[1]
    assert main(["train-demos", *TASK, "--out", str(out), "--resume"]) == 0  # no limit now
    assert checkpoint_iterations(out) == [1, 2, 4] and not run_time(out)[1]
    capsys.readouterr()
    evaluate = ["evaluate", "--task", "block-stacking", "--goal-height", "2", "--runs", "1", "--seed", "1", "--json"]
    assert main([*evaluate, "--policy", str(out), "--checkpoint", "1", "--out", str(tmp_path / "ev")]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert (metrics["checkpoint"], metrics["policy"]) == (1, "run-it1")
    trials = [json.loads(line) for line in (tmp_path / "ev" / "trials.jsonl").read_text().splitlines()]
    assert trials[0]["policy"] == "run-it1"
    refusals = [
        ([str(out), "--checkpoint", "2", "--out", str(tmp_path / "ev"), "--resume"],
         "holds a trial of policy 'run-it1', seed 1, not of this evaluation"),  # never two checkpoints' trials
        ([str(out), "--checkpoint", "3", "--out", str(tmp_path / "ev3")],
         "has no complete checkpoint of iteration 3: its complete ones are of iterations 1, 2, 4"),
        (["oracle", "--checkpoint", "1", "--out", str(tmp_path / "ev-oracle")],
         "--checkpoint needs a training run's folder as --policy, not 'oracle'"),
    ]
    for policy, message in refusals:
        assert main([*evaluate, "--policy", *policy]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], err
    assert main([*evaluate, "--policy", str(out), "--out", str(tmp_path / "ev-latest")]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert (metrics["checkpoint"], metrics["policy"]) == (4, "run"), "the latest, named as before"
