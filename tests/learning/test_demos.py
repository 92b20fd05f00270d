import json
from pathlib import Path

import numpy as np
import pytest
from gymnasium import spaces

from romannet.errors import RomannetError
from romannet.learning import demos as demos_module
from romannet.learning.demos import (
    FORMAT,
    INDEX,
    DemoFolder,
    action_rotations,
    episode_config,
    play,
    record_demos,
    split_seed,
    total_reward,
)

CONFIG = {"preset": "cpu", "task": {"name": "synthetic"}, "env": {"rotations": 4}, "model": {"channels": 4}}


def record(synthetic, folder, episodes, split="train", reward_key="total_reward", config=CONFIG):
    make_env, oracle = synthetic
    env = make_env(reward_key)
    demos = DemoFolder.create_or_continue(folder, "synthetic", split, config, env)
    record_demos(env, oracle(env), demos, episodes)
    return demos


def test_seeds_are_even_for_training_and_odd_for_test():
    assert [split_seed("train", k) for k in range(4)] == [0, 2, 4, 6]
    assert [split_seed("test", k) for k in range(4)] == [1, 3, 5, 7]
    with pytest.raises(RomannetError, match="unknown split"):
        split_seed("val", 0)


def test_play_yields_each_step_with_the_observation_before_and_after_it(synthetic):
    make_env, oracle = synthetic
    env = make_env()
    transitions = list(play(env, oracle(env), 6, "train"))
    first, _ = make_env().reset(seed=6)
    assert env.mode == "train" and len(transitions) == 2, "a pick, then a place that ends the episode"
    np.testing.assert_array_equal(transitions[0].observation["height"], first["height"])
    assert transitions[0].next_observation is transitions[1].observation, "one step's result is the next's input"
    assert transitions[0].next_observation["holding"] == 1, "the pick's result: the block held"
    assert [int(step.action[0]) for step in transitions] == [1, 2], "pick, place"
    assert transitions[-1].next_info["total_reward"] == 1.0


def test_the_total_is_the_tasks_total_reward_else_its_progress():
    assert total_reward({"total_reward": 0.5, "progress": 1.0}) == 0.5
    assert total_reward({"progress": 0.75}) == 0.75


@pytest.mark.parametrize("reward_key", ["total_reward", "progress"])
def test_only_episodes_above_0_99_are_kept_and_round_trip(synthetic, tmp_path, reward_key):
    demos = record(synthetic, tmp_path / "d", 4, reward_key=reward_key)
    index = json.loads((tmp_path / "d" / INDEX).read_text())
    assert [e["seed"] for e in index["episodes"]] == [0, 2, 6, 8], "seed 4 fails (4 % 6 == 4) and is skipped"
    assert index["rejected"] == [{"seed": 4, "steps": 2, "total": 0.0}]
    assert index["format"] == FORMAT == "romannet-demos/2" and "action_layout" not in index
    assert index["rotations"] == 4 and index["map_shape"] == [12, 10]
    assert index["config"] == {"task": {"name": "synthetic"}, "env": {"rotations": 4}}, "the learners' sections go"
    assert all(e["total"] == 1.0 and e["primitives"] == ["pick", "place"] for e in index["episodes"])
    episode = DemoFolder.open(tmp_path / "d").episode(2)
    make_env, _ = synthetic
    env = make_env()
    first, _ = env.reset(seed=6)
    assert episode.seed == 6 and episode.color.dtype == np.uint8 and episode.height.dtype == np.float32
    np.testing.assert_array_equal(episode.color[0], first["color"])
    np.testing.assert_array_equal(episode.height[0], first["height"])
    assert episode.actions.shape == (2, 4) and episode.actions.dtype == np.int64
    assert tuple(episode.actions[0]) == (1, 1, *env.block), "the pick"
    assert tuple(episode.actions[1]) == (2, (1 + 6 % 4) % 4, *env.target), "the place, turned by seed % R"
    np.testing.assert_array_equal(episode.rewards, [0.0, 1.0])
    assert len(demos) == 4


def test_the_test_split_uses_odd_seeds(synthetic, tmp_path):
    record(synthetic, tmp_path / "t", 2, split="test")
    index = json.loads((tmp_path / "t" / INDEX).read_text())
    assert index["split"] == "test" and [e["seed"] for e in index["episodes"]] == [1, 3]
    assert DemoFolder.open(tmp_path / "t").episode(1).seed == 3


def test_episodes_load_lazily_one_by_one(synthetic, tmp_path, monkeypatch):
    record(synthetic, tmp_path / "d", 3)
    loaded = []
    real = demos_module.safetensors.numpy.load_file
    monkeypatch.setattr(demos_module.safetensors.numpy, "load_file", lambda p: loaded.append(p.name) or real(p))
    demos = DemoFolder.open(tmp_path / "d")
    assert len(demos) == 3 and loaded == []
    demos.episode(1)
    assert loaded == ["episode-000001.safetensors"]


def test_recording_again_continues_after_the_last_seed_tried(synthetic, tmp_path):
    record(synthetic, tmp_path / "d", 2)
    first = (tmp_path / "d" / "episode-000000.safetensors").read_bytes()
    demos = record(synthetic, tmp_path / "d", 4)
    assert [e["seed"] for e in demos.index["episodes"]] == [0, 2, 6, 8]
    assert (tmp_path / "d" / "episode-000000.safetensors").read_bytes() == first, "episodes written are kept"
    with pytest.raises(RomannetError, match="holds train demonstrations of 'synthetic'"):
        record(synthetic, tmp_path / "d", 5, split="test")
    other = {**CONFIG, "env": {"rotations": 8}}
    with pytest.raises(RomannetError, match="recorded with env.rotations=4, this run has 8"):
        record(synthetic, tmp_path / "d", 5, config=other)


def test_an_oracle_that_never_succeeds_stops_the_recording(synthetic, tmp_path, monkeypatch):
    make_env, oracle = synthetic
    env = make_env()
    monkeypatch.setattr(oracle, "reset", lambda self, seed: setattr(self, "fails", True))
    demos = DemoFolder.create_or_continue(tmp_path / "d", "synthetic", "train", CONFIG, env)
    with pytest.raises(RomannetError, match="last 20 episodes"):
        record_demos(env, oracle(env), demos, 1)
    assert len(DemoFolder.open(tmp_path / "d").index["rejected"]) == 20, "what was tried is saved"


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        ("delete", "is missing"),
        ("truncate", "truncated or corrupt"),
        ("flip", "sha256 mismatch"),
    ],
)
def test_a_bad_episode_file_is_reported_in_one_line(synthetic, tmp_path, damage, message):
    record(synthetic, tmp_path / "d", 2)
    path = tmp_path / "d" / "episode-000001.safetensors"
    data = bytearray(path.read_bytes())
    if damage == "delete":
        path.unlink()
    elif damage == "truncate":
        path.write_bytes(bytes(data[:-10]))
    else:
        data[-1] ^= 0xFF
        path.write_bytes(bytes(data))
    demos = DemoFolder.open(tmp_path / "d")
    demos.episode(0)
    with pytest.raises(RomannetError, match=message) as error:
        demos.episode(1)
    assert "\n" not in str(error.value) and "episode-000001" in str(error.value)
    if damage != "flip":
        with pytest.raises(RomannetError, match=message):
            demos.check_files(2)


def test_a_missing_or_corrupt_index_is_refused(tmp_path):
    with pytest.raises(RomannetError, match="holds no demonstrations"):
        DemoFolder.open(tmp_path)
    (tmp_path / INDEX).write_text('{"format": "romannet-demos/2", "task"')
    with pytest.raises(RomannetError, match="truncated or corrupt"):
        DemoFolder.open(tmp_path)
    for text in ('{"format": "romannet-demos/2", "task": "synthetic"}', "[]"):
        (tmp_path / INDEX).write_text(text)
        with pytest.raises(RomannetError, match="is not a romannet-demos/2 index"):
            DemoFolder.open(tmp_path)


def test_a_folder_of_the_old_format_is_refused_in_one_line_with_advice_to_record_it_again(synthetic, tmp_path):
    record(synthetic, tmp_path / "d", 1)
    index = json.loads((tmp_path / "d" / INDEX).read_text())
    old = {**index, "format": "romannet-demos/1", "action_layout": "pick-place"}
    (tmp_path / "d" / INDEX).write_text(json.dumps(old))
    for attempt in (lambda: DemoFolder.open(tmp_path / "d"), lambda: record(synthetic, tmp_path / "d", 2)):
        with pytest.raises(RomannetError) as error:
            attempt()
        message = str(error.value)
        assert "\n" not in message and 'is of format "romannet-demos/1", not romannet-demos/2' in message
        assert "record the demonstrations again with `romannet demos`" in message


def test_the_rotations_are_read_from_the_action_space_and_other_action_spaces_are_refused(synthetic):
    make_env, _ = synthetic
    assert action_rotations(make_env().action_space) == 4
    for space in (spaces.MultiDiscrete([12, 10, 12, 10, 4]), spaces.MultiDiscrete([2, 4, 12, 10]), spaces.Discrete(3)):
        with pytest.raises(RomannetError, match="is not MultiDiscrete \\[3, R, H, W\\]") as error:
            action_rotations(space)
        assert "\n" not in str(error.value) and " ".join(str(space).split()) in str(error.value), "names the space"


def test_a_key_added_since_the_recording_counts_as_recorded_with_its_default(tmp_path):
    from romannet.typed_config import first_difference

    recorded = {"env": {"rotations": 8}}
    defaults = {"env": {"rotations": 18, "pick_span": "full"}}
    assert first_difference(recorded, {"env": {"rotations": 8, "pick_span": "full"}}, defaults) is None
    assert first_difference(recorded, {"env": {"rotations": 8, "pick_span": "half"}}, defaults) == (
        "env.pick_span", "full", "half")
    assert first_difference(recorded, {"env": {"rotations": 4, "pick_span": "full"}}, defaults) == (
        "env.rotations", 8, 4)


@pytest.mark.parametrize(("task", "refused"), [("towers-of-hanoi", True), ("sweeping-piles", False)])
def test_a_recording_made_before_ravens_suction_tip_is_refused_unless_its_task_has_no_suction(task, refused):
    """A folder recorded before ``sim.suction_tip_radius`` existed gripped with the cup, the key's default."""
    from romannet.config import RunConfig, load_config
    from romannet.typed_config import as_dict

    config = as_dict(load_config("ravens-cpu", [f"task.name='{task}'"]))
    recorded = {**config, "sim": {k: v for k, v in config["sim"].items() if k != "suction_tip_radius"}}
    demos = DemoFolder(Path("d"), {"config": episode_config(recorded)})
    if refused:
        with pytest.raises(RomannetError, match="recorded with sim.suction_tip_radius=0.012, this run has 0.001"):
            demos.check_config(config, as_dict(RunConfig()))
    else:
        demos.check_config(config, as_dict(RunConfig()))


def test_demonstrations_of_another_revision_of_their_task_are_refused_in_one_line(synthetic, tmp_path):
    make_env, oracle = synthetic
    env = make_env("total_reward")
    demos = DemoFolder.create_or_continue(tmp_path / "d", "synthetic", "train", CONFIG, env, revision=2)
    record_demos(env, oracle(env), demos, 1)
    DemoFolder.open(tmp_path / "d").check_revision(2)
    for attempt in (lambda: DemoFolder.open(tmp_path / "d").check_revision(3),
                    lambda: DemoFolder.create_or_continue(tmp_path / "d", "synthetic", "train", CONFIG, env,
                                                          revision=3)):
        with pytest.raises(RomannetError) as error:
            attempt()
        message = str(error.value)
        assert "\n" not in message
        assert "recorded with revision 2 of 'synthetic', this romannet draws revision 3" in message
    assert len(DemoFolder.open(tmp_path / "d")) == 1, "nothing recorded is lost"
    index = json.loads((tmp_path / "d" / INDEX).read_text())
    del index["task_revision"]  # a folder recorded before revisions were
    (tmp_path / "d" / INDEX).write_text(json.dumps(index))
    DemoFolder.open(tmp_path / "d").check_revision(1)


def test_train_demos_refuses_a_towers_of_hanoi_recording_of_an_earlier_revision(tmp_path, capsys):
    from romannet.cli import main
    from romannet.tasks import TASKS

    data = tmp_path / "demos"
    revision = TASKS["towers-of-hanoi"].revision
    assert revision >= 2
    assert main(["demos", "--task", "towers-of-hanoi", "--episodes", "1", "--out", str(data)]) == 0
    index = json.loads((data / INDEX).read_text())
    assert index["task_revision"] == revision
    (data / INDEX).write_text(json.dumps({**index, "task_revision": 1}))  # the one-colour stand's
    code = main(["train-demos", "--task", "towers-of-hanoi", "--learner", "transporter", "--demos", "1", "--data",
                 str(data), "--iterations", "1", "--out", str(tmp_path / "run"), "--set", "transporter.channels=4"])
    assert code != 0 and not (tmp_path / "run").exists()
    assert (f"recorded with revision 1 of 'towers-of-hanoi', this romannet draws revision {revision}"
            in capsys.readouterr().err)
