import json

import pytest

from romannet.cli import main
from romannet.tasks import make_task

TINY = ["--set", "model.channels=4", "--set", "env.rotations=4", "--set", "learning.checkpoint_every=2"]


def test_train_resume_evaluate_and_show_a_run(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["train", "--task", "block-stacking", "--goal-height", "2", "--iterations", "3", "--out", str(out), *TINY]
    assert main(args) == 0
    config = json.loads((out / "config.json").read_text())
    assert config["model"]["channels"] == 4 and config["learning"]["method"] == "pac-romannet"
    assert config["task"] == {"name": "block-stacking", "objects": 10, "goal_height": 2, "cases": "",
                              "train_drop_region": 1.0}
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


def test_the_training_drop_region_shapes_the_training_scenes_and_not_the_evaluations(tmp_path, monkeypatch):
    import romannet.evaluation.factory as factory

    built = []

    def recording_make_task(name, **options):
        built.append(options)
        return make_task(name, **options)

    monkeypatch.setattr(factory, "make_task", recording_make_task)
    out = tmp_path / "run"
    clutter = ["--task", "clutter-removal", "--objects", "3"]
    assert main(["train", *clutter, "--iterations", "1", "--out", str(out), *TINY,
                 "--set", "task.train_drop_region=0.4"]) == 0
    assert main(["evaluate", *clutter, "--policy", str(out), "--runs", "1", "--out", str(tmp_path / "ev")]) == 0
    assert built == [{"objects": 3, "drop_region": 0.4}, {"objects": 3}]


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


def train(out, *extra, iterations=2):
    """``romannet train`` of a tiny block-stacking run into ``out``: its exit status."""
    return main(["train", "--task", "block-stacking", "--goal-height", "2", "--iterations", str(iterations),
                 "--out", str(out), *TINY, *extra])


def error_lines(capsys) -> list[str]:
    """The error lines on stderr (progress lines left out)."""
    return [line for line in capsys.readouterr().err.splitlines() if line.startswith("romannet: error:")]


def test_a_refused_resume_writes_nothing_and_a_log_row_cut_off_mid_write_is_dropped(tmp_path, capsys):
    out = tmp_path / "run"
    assert train(out) == 0
    saved = (out / "config.json").read_bytes()
    with (out / "log.jsonl").open("a") as log:
        log.write('{"iteration": 2, "primitive": "pi')  # killed while writing a row past the checkpoint
    capsys.readouterr()
    resume = ["train", "--task", "block-stacking", "--iterations", "3", "--out", str(out), "--resume"]
    assert main([*resume, "--set", "model.channels=8"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "was saved for a different model" in err[0]
    assert (out / "config.json").read_bytes() == saved, "the refused resume wrote nothing"
    assert main(resume) == 0
    rows = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert [row["iteration"] for row in rows] == [0, 1, 2]
    provenance = json.loads((out / "config.json").read_text())["provenance"]
    assert [record["command"].endswith("--resume") for record in provenance] == [False, True], "the run's history"
    first = provenance[0]
    assert set(first) == {"romannet", "git_commit", "command", "date", "machine", "device"}
    assert first["device"]["asked"] == "auto"
    assert first["command"].startswith("romannet train --task block-stacking") and first["date"].startswith("20")
    assert {"cpu", "cores", "torch", "torch_threads"} <= set(first["machine"])
    assert first["git_commit"] is None or len(first["git_commit"]) == 40


def test_a_fresh_run_into_a_folder_of_an_earlier_one_needs_overwrite(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "config.json").write_text("{}\n")
    (out / "log.jsonl").write_text('{"iteration": 0}\n')  # it died before its first checkpoint
    (out / "notes.txt").write_text("mine")
    assert train(out) == 2
    err = error_lines(capsys)
    assert len(err) == 1 and "stopped before its first checkpoint (config.json, log.jsonl): pass --overwrite" in err[0]
    assert (out / "log.jsonl").read_text() == '{"iteration": 0}\n', "nothing appended"
    assert main(["train", "--task", "block-stacking", "--out", str(out), "--resume"]) == 2
    assert "no checkpoint" in (err := error_lines(capsys))[0] and "start afresh with --overwrite" in err[0]
    assert train(out, "--overwrite") == 0
    assert len((out / "log.jsonl").read_text().splitlines()) == 2, "the earlier log was removed, not appended to"
    assert (out / "notes.txt").read_text() == "mine", "only the run's own files are removed"
    assert train(out) == 2 and "already holds a training run: pass --resume" in error_lines(capsys)[0]
    with pytest.raises(SystemExit):
        train(out, "--overwrite", "--resume")


def test_a_folder_in_use_is_refused_naming_its_holder(tmp_path, capsys, hold_lock):
    out = tmp_path / "run"
    holder = hold_lock(out, "romannet train --out run")
    assert train(out) == 2
    err = error_lines(capsys)
    assert len(err) == 1 and f"in use by process {holder.pid} " in err[0] and "(romannet train --out run)" in err[0]
    assert sorted(p.name for p in out.iterdir()) == [".romannet.lock"], "nothing written"


def test_bad_folders_are_refused_before_the_first_iteration(tmp_path, capsys):
    a_file = tmp_path / "file"
    a_file.write_text("x")
    assert train(a_file) == 2 and "is a file, not a folder" in error_lines(capsys)[0]
    out = tmp_path / "run"
    out.mkdir()
    (out / "checkpoints").write_text("x")
    assert train(out) == 2
    assert "run/checkpoints is a file, not a folder" in error_lines(capsys)[0]
    assert sorted(p.name for p in out.iterdir()) == ["checkpoints"], "no config.json, no log"
    evaluation = tmp_path / "ev"
    evaluation.mkdir()
    (evaluation / "trials.jsonl").write_text("")
    assert train(evaluation) == 2 and "holds an evaluation (trials.jsonl), not a training run" in error_lines(capsys)[0]


def test_a_checkpoint_that_cannot_be_written_mid_run_is_one_line_and_keeps_the_last_good_one(tmp_path, capsys,
                                                                                             monkeypatch):
    import errno
    import os

    from romannet.learning import checkpoint

    out = tmp_path / "run"
    real_save = checkpoint._save_torch
    saves = []

    def disk_full_at_the_second_save(tensors, path):
        if path.name == "model.safetensors":
            saves.append(path)
        if len(saves) == 2:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real_save(tensors, path)

    monkeypatch.setattr(checkpoint, "_save_torch", disk_full_at_the_second_save)
    assert train(out, iterations=3) == 2
    err = error_lines(capsys)
    assert len(err) == 1 and "cannot save the checkpoint of iteration 3" in err[0]
    assert "No space left on device (the last good checkpoint, ckpt-00000002, is kept)" in err[0]
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["ckpt-00000002", "latest"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--seed", "-5"], "--seed must be >= 0, got -5"),
        (["--set", "model.channels=0"], "config model: channels must be >= 1, got 0"),
        (["--set", "learning.seed=-5"], "config learning: seed must be >= 0, got -5"),
    ],
)
def test_out_of_range_settings_are_refused_before_anything_is_written(tmp_path, capsys, args, message):
    assert train(tmp_path / "run", *args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not (tmp_path / "run").exists()
