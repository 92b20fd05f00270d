import json

import imageio.v3 as iio
import pytest

from romannet.cli import main
from romannet.evaluation.records import read_trials


def test_evaluate_writes_metrics_trials_and_prints_a_table(tmp_path, capsys):
    out = tmp_path / "ev"
    assert main(["evaluate", "--task", "block-stacking", "--goal-height", "2", "--policy", "oracle", "--runs", "2",
                 "--seed", "5", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "stack-2" in printed and "cases fully completed: 1/1" in printed
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics) == {"task", "policy", "runs", "completion_rate", "pick_success_rate", "action_efficiency",
                            "cases_fully_completed", "cases"}
    assert metrics["runs"] == 2 and metrics["completion_rate"] == 1.0 and metrics["action_efficiency"] == 1.0
    trials = read_trials(out / "trials.jsonl")
    assert [t.seed for t in trials] == [5, 6], "each trial is seeded by its index"
    assert all(t.ideal_actions == 2 and t.done for t in trials)


def test_evaluate_json_prints_only_the_json(tmp_path, capsys):
    assert main(["evaluate", "--task", "clutter-removal", "--objects", "2", "--policy", "random", "--runs", "1",
                 "--out", str(tmp_path / "ev"), "--json"]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics["cases"][0]["case"] == "clutter-2" and metrics["cases"][0]["runs"] == 1


def test_evaluate_a_ravens_task_reports_mean_reward_and_success_rate(tmp_path, capsys):
    out = tmp_path / "ev"
    assert main(["evaluate", "--task", "place-red-in-green", "--policy", "oracle", "--runs", "2",
                 "--seed", "1", "--seed-step", "2", "--out", str(out), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == json.loads((out / "metrics.json").read_text())
    assert printed["mean_reward"] == 1.0 and printed["success_rate"] == 1.0
    assert printed["cases"][0]["mean_reward"] == 1.0
    assert json.loads((out / "config.json").read_text())["preset"] == "ravens-cpu", "the task's default preset"
    assert [t.seed for t in read_trials(out / "trials.jsonl")] == [1, 3], "the odd seeds: Ravens' test split"


def test_evaluate_the_test_split_of_assembling_kits(tmp_path, capsys):
    assert main(["evaluate", "--task", "assembling-kits", "--policy", "oracle", "--runs", "1", "--seed", "1",
                 "--split", "test", "--out", str(tmp_path / "ev"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["mean_reward"] == 1.0, "the oracle solves the unseen shapes too"
    assert [t.split for t in read_trials(tmp_path / "ev" / "trials.jsonl")] == ["test"], "a replay resets to it"
    assert main(["evaluate", "--task", "assembling-kits", "--policy", "oracle", "--runs", "2", "--seed", "1",
                 "--out", str(tmp_path / "ev"), "--json", "--resume"]) == 2, "the train split's trials cannot join"
    assert "holds trials of the test split, not the train one" in capsys.readouterr().err
    from romannet.config import load_config
    from romannet.envs.policies import make_scripted_policy
    from romannet.evaluation.factory import make_env
    from romannet.evaluation.harness import run_trial
    from romannet.tasks.ravens.assembling_kits import TEST_SHAPES

    config = load_config("ravens-cpu", ["task.name='assembling-kits'"])
    env = make_env(config.task, config.sim, config.env)
    env.task.max_steps = 1  # the kinds are drawn at reset; one step is enough to see them
    run_trial(env, make_scripted_policy("oracle", env), None, 0, 1, "oracle", "test")
    assert set(env.task.kinds) <= set(TEST_SHAPES)
    env.close()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--task", "clutter-removal", "--policy", "expert"], "unknown policy 'expert'"),
        (["--task", "clutter-removal", "--policy", "runs/missing"], "unknown policy 'runs/missing': no run folder"),
        (["--task", "stacking", "--policy", "oracle"], "unknown task 'stacking'"),
        (["--task", "clutter-removal", "--goal-height", "3", "--policy", "oracle"], "--goal-height does not apply"),
        (["--task", "block-stacking", "--goal-height", "9", "--policy", "oracle"], "goal_height must be in [2, 5]"),
        (["--task", "clutter-removal", "--policy", "oracle", "--runs", "0"], "--runs must be >= 1"),
        (["--task", "clutter-removal", "--policy", "oracle", "--seed-step", "0"], "--seed-step must be >= 1"),
    ],
)
def test_evaluate_refuses_bad_input_in_one_line(tmp_path, capsys, args, message):
    assert main(["evaluate", *args, "--out", str(tmp_path / "ev")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_evaluate_refuses_a_folder_that_holds_no_training_run_in_one_line(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["evaluate", "--task", "block-stacking", "--policy", str(tmp_path / "empty"),
                 "--out", str(tmp_path / "ev")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is no training run's folder: it holds no config.json" in err[0]


def test_show_writes_an_episode_gif(tmp_path):
    out = tmp_path / "episode.gif"
    args = ["show", "--task", "block-stacking", "--goal-height", "2", "--policy", "oracle", "--out", str(out)]
    assert main(args) == 0
    frames = iio.imread(out)
    assert frames.shape[0] == 4, "start, two actions, end"
    assert frames.shape[-1] == 3
    assert main(["show", "--task", "block-stacking", "--policy", "oracle", "--out", str(tmp_path / "e.avi")]) == 2


def test_evaluate_resume_keeps_the_finished_trials_and_runs_the_others(tmp_path, capsys):
    command = ["evaluate", "--task", "block-stacking", "--goal-height", "2", "--policy", "oracle", "--runs", "3",
               "--seed", "5", "--json"]
    whole, part = tmp_path / "whole", tmp_path / "part"
    assert main([*command, "--out", str(whole)]) == 0
    expected = json.loads(capsys.readouterr().out)
    lines = (whole / "trials.jsonl").read_text().splitlines(keepends=True)
    part.mkdir()
    (part / "config.json").write_text((whole / "config.json").read_text())
    (part / "trials.jsonl").write_text(lines[0] + lines[1][:40])  # stopped while writing the second trial
    kept = read_trials(whole / "trials.jsonl")[0]
    assert main([*command, "--out", str(part), "--resume"]) == 0
    assert json.loads(capsys.readouterr().out) == expected
    trials = read_trials(part / "trials.jsonl")
    assert [t.seed for t in trials] == [5, 6, 7] and trials[0].wall_time_s == kept.wall_time_s, "trial 0 kept"


def test_evaluate_resume_refuses_an_evaluation_of_another_configuration_in_one_line(tmp_path, capsys):
    out = tmp_path / "ev"
    command = ["evaluate", "--task", "block-stacking", "--policy", "oracle", "--runs", "1", "--out", str(out)]
    assert main([*command, "--goal-height", "2"]) == 0
    capsys.readouterr()
    assert main([*command, "--goal-height", "3", "--resume"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds an evaluation of another configuration" in err[0]
    assert len(read_trials(out / "trials.jsonl")) == 1, "nothing saved is lost"


ORACLE = ["evaluate", "--task", "block-stacking", "--goal-height", "2", "--policy", "oracle", "--runs", "1", "--json"]


def test_a_finished_evaluation_is_replaced_only_with_overwrite_and_the_default_folder_as_it_stands(
        tmp_path, capsys, monkeypatch):
    out = tmp_path / "ev"
    assert main([*ORACLE, "--out", str(out)]) == 0
    trials = (out / "trials.jsonl").read_text()
    capsys.readouterr()
    assert main([*ORACLE, "--seed", "3", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "already holds an evaluation (trials.jsonl, metrics.json)" in err[0]
    assert (out / "trials.jsonl").read_text() == trials, "nothing saved is lost"
    assert main([*ORACLE, "--seed", "3", "--out", str(out), "--overwrite"]) == 0
    assert [t.seed for t in read_trials(out / "trials.jsonl")] == [3]
    provenance = json.loads((out / "config.json").read_text())["provenance"]
    assert len(provenance) == 1 and provenance[0]["command"].endswith("--overwrite")
    monkeypatch.chdir(tmp_path)
    for seed in ("4", "5"):  # as README's first command, run twice
        assert main([*ORACLE, "--seed", seed]) == 0
    assert [t.seed for t in read_trials(tmp_path / "out/evaluate/block-stacking-oracle/trials.jsonl")] == [5]


def test_evaluate_refuses_a_folder_in_use_or_of_another_kind_and_too_much_clutter(tmp_path, capsys, hold_lock):
    run = tmp_path / "run"
    run.mkdir()
    (run / "log.jsonl").write_text("")
    assert main([*ORACLE, "--out", str(run)]) == 2
    assert "holds a training run (log.jsonl), not an evaluation" in capsys.readouterr().err
    holder = hold_lock(tmp_path / "ev", "romannet evaluate --out ev")
    assert main([*ORACLE, "--out", str(tmp_path / "ev")]) == 2
    assert f"in use by process {holder.pid}" in capsys.readouterr().err
    assert main(["evaluate", "--task", "clutter-removal", "--objects", "1000", "--policy", "oracle",
                 "--out", str(tmp_path / "many")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--objects) = 1000: the workspace holds at most 54 dropped blocks" in err[0]
    assert not (tmp_path / "many").exists()


def test_show_checks_where_it_writes_before_it_plays_the_episode(tmp_path, capsys, monkeypatch):
    from romannet.evaluation import episodes

    monkeypatch.setattr(episodes, "record_episode", lambda *a: pytest.fail("the episode was played"))
    a_file = tmp_path / "file"
    a_file.write_text("x")
    show = ["show", "--task", "block-stacking", "--policy", "oracle", "--out"]
    assert main([*show, str(a_file / "episode.gif")]) == 2
    assert "file is a file, not a folder" in capsys.readouterr().err
    (tmp_path / "e.gif").mkdir()
    assert main([*show, str(tmp_path / "e.gif")]) == 2
    assert "is a folder: give the episode's file" in capsys.readouterr().err
    assert main([*show, str(tmp_path / "f.gif"), "--fps", "0"]) == 2
    assert "--fps must be > 0, got 0.0" in capsys.readouterr().err
