import json
import sys
from functools import partial

import pytest
import torch

from romannet.cli import main
from romannet.config import load_config
from romannet.devices import describe, resolve_device
from romannet.evaluation.factory import make_env
from romannet.learning.actors import ActorLearner, actor_trial_seed
from romannet.learning.agent import build_model
from romannet.learning.checkpoint import load_checkpoint
from romannet.learning.config import MAX_ACTORS
from romannet.learning.trainer import LOG_NAME, TRAINING_SEED_BASE

TINY = ["model.channels=4", "env.rotations=4", "learning.checkpoint_every=3"]
TRAIN = ["train", "--task", "block-stacking", "--goal-height", "2", *[a for s in TINY for a in ("--set", s)]]


def _rows(run_dir):
    return [json.loads(line) for line in (run_dir / LOG_NAME).read_text().splitlines()]


def _config(actors=1):
    return load_config("cpu", ["task.name='block-stacking'", "task.goal_height=2", *TINY, f"learning.actors={actors}"])


def _learner(run_dir):
    config = _config()
    env = make_env(config.task, config.sim, config.env)
    return ActorLearner(env, partial(make_env, config.task, config.sim, config.env), config.model, config.learning,
                        run_dir)


def test_two_actors_train_checkpoint_and_resume(local_ray, tmp_path):
    out = tmp_path / "run"
    assert main([*TRAIN, "--iterations", "6", "--actors", "2", "--publish-every", "2", "--out", str(out)]) == 0
    config = json.loads((out / "config.json").read_text())
    assert config["learning"]["actors"] == 2 and config["learning"]["publish_every"] == 2
    device = config["provenance"][0]["device"]
    assert device["asked"] == "auto" and device["workers"] == [describe(resolve_device("auto"))] * 2
    rows = _rows(out)
    assert [r["iteration"] for r in rows] == list(range(6))
    assert all(r["actor"] in (0, 1) and r["label"] is not None and r["loss"] is not None for r in rows)
    checkpoint = load_checkpoint(out)
    assert checkpoint.iteration == 6 and set(checkpoint.state["actor_trials"]) == {"0", "1"}
    tiny = _config()
    torch.manual_seed(0)  # the learner's initial weights
    initial = build_model(tiny.model, make_env(tiny.task, tiny.sim, tiny.env)).state_dict()
    assert any(not torch.equal(initial[k], v) for k, v in checkpoint.model.items()), "the weights were trained"

    assert main(["train", "--task", "block-stacking", "--iterations", "10", "--out", str(out), "--resume"]) == 0
    rows = _rows(out)
    assert [r["iteration"] for r in rows] == list(range(10)), "the actors' run resumed from its checkpoint"
    assert {r["actor"] for r in rows} == {0, 1}
    assert load_checkpoint(out).iteration == 10


def test_a_killed_actor_is_replaced_and_the_run_completes(local_ray, tmp_path, caplog):
    learner = _learner(tmp_path)  # one actor: only its replacement can finish the run

    def kill(row):
        if row["iteration"] == 1:
            local_ray.kill(learner.fleet.actors[0])

    learner.run(5, kill)
    assert learner.iteration == 5 and not learner.interrupted
    rows = _rows(tmp_path)
    assert [r["iteration"] for r in rows] == list(range(5))
    restarted = [i for i, r in enumerate(rows) if "events" in r]
    assert len(restarted) == 1 and "actor 0 crashed" in rows[restarted[0]]["events"][0]
    assert "replaced by a new one" in caplog.text
    first_new_trial = max(r["trial"] for r in rows[:2]) + 1
    assert all(r["trial"] >= first_new_trial for r in rows[restarted[0]:]), "the replacement plays new trials"
    assert load_checkpoint(tmp_path).iteration == 5


def test_ctrl_c_with_actors_saves_and_stops(local_ray, tmp_path, check_ctrl_c):
    check_ctrl_c(_learner(tmp_path), tmp_path)


def test_an_unreachable_address_is_refused_at_once(tmp_path, capsys):
    assert main([*TRAIN, "--actors", "2", "--ray-address", "127.0.0.1:1", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot reach the Ray cluster at 127.0.0.1:1" in err[0]
    assert not (tmp_path / "r").exists(), "refused before anything is written"


def test_without_ray_one_actor_trains_and_more_say_how_to_install(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now fails
    assert main([*TRAIN, "--iterations", "1", "--actors", "2", "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--actors 2 needs Ray: pip install 'romannet[ray]'" in err[0]
    assert main([*TRAIN, "--iterations", "1", "--actors", "1", "--out", str(tmp_path / "b")]) == 0
    assert len(_rows(tmp_path / "b")) == 1


@pytest.mark.parametrize(("flag", "value", "message"), [("--actors", "0", "--actors must be >= 1, got 0"),
                                                        ("--actors", "1001", "actors must be in [1, 1000]"),
                                                        ("--publish-every", "0", "--publish-every must be >= 1")])
def test_bad_actor_settings_are_refused_in_one_line(tmp_path, capsys, flag, value, message):
    assert main([*TRAIN, flag, value, "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_actor_scenes_are_apart_from_training_and_evaluation_seeds():
    seeds = {actor_trial_seed(seed, actor, trial) for seed in (0, 1, 997_999) for actor in (0, 1, MAX_ACTORS - 1)
             for trial in (0, 1, 1_000_002)}
    assert len(seeds) == 27, "distinct across runs, actors and trials"
    one_process_max = TRAINING_SEED_BASE + 997_999 * 1_000_003 + 1_000_002
    assert min(seeds) > one_process_max
