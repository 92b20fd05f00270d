import json
import math
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from romannet.ravens import env_id, register
from romannet.ravens.env import RavensEnv
from romannet.ravens.evaluate import episode_seed, evaluate
from romannet.ravens.policies import make_scripted_policy
from romannet.ravens.tasks.base import RavensAction


def test_passes_the_gymnasium_checker(small_ravens):
    env = RavensEnv("align-box-corner", small_ravens)
    check_env(env, skip_render_check=True)
    env.close()


def test_every_task_registers_under_its_camel_case_name(small_ravens):
    ids = register()
    assert ids["place-red-in-green"] == env_id("place-red-in-green") == "romannet/PlaceRedInGreen-v0"
    assert len(ids) == 10
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # gymnasium warns that it replaces an id
        register(replace=True)
    env = gymnasium.make("romannet/BlockInsertion-v0", ravens=small_ravens)
    observation, info = env.reset(seed=1)
    assert observation["height"].shape == (160, 80) and set(observation) == {"color", "height"}
    assert env.action_space.nvec.tolist() == [160, 80, 160, 80, 36]
    assert info["total_reward"] == 0.0 and info["max_steps"] == 3
    env.close()


def test_pixel_actions_and_world_actions_round_trip(small_ravens):
    env = RavensEnv("place-red-in-green", small_ravens)
    action = np.array([10, 20, 150, 5, 35])
    world = env.pixel_to_world(action)
    assert world.theta == pytest.approx(-math.radians(10))
    assert env.world_to_pixel(world).tolist() == action.tolist()
    assert env.snap(RavensAction((0.5011, 0.0), (0.3, 0.2), math.radians(14))).theta == pytest.approx(math.radians(10))
    with pytest.raises(ValueError, match="rotation index"):
        env.pixel_to_world(np.array([0, 0, 0, 0, 36]))
    env.close()


def test_a_step_rewards_the_change_of_the_total_and_the_step_limit_truncates(small_ravens):
    env = RavensEnv("block-insertion", small_ravens)
    observation, info = env.reset(seed=1)
    policy = make_scripted_policy("random", env)
    policy.reset(1)
    totals = [0.0]
    for step in range(3):
        observation, reward, terminated, truncated, info = env.step(policy.act(observation, info))
        assert reward == pytest.approx(info["total_reward"] - totals[-1])
        totals.append(info["total_reward"])
        assert info["steps"] == step + 1 and truncated == (step == 2 and not terminated)
    env.close()


def test_evaluate_writes_episodes_and_ravens_metrics(small_ravens, tmp_path):
    env = RavensEnv("align-box-corner", small_ravens)
    summary = evaluate(env, make_scripted_policy("oracle", env), "oracle", runs=2, seed=0, out=tmp_path)
    env.close()
    assert summary["mean_reward"] > 0.99 and summary["success_rate"] == 1.0 and summary["runs"] == 2
    assert json.loads((tmp_path / "metrics.json").read_text()) == summary
    episodes = [json.loads(line) for line in (tmp_path / "episodes.jsonl").read_text().splitlines()]
    assert [e["seed"] for e in episodes] == [episode_seed(0, 0), episode_seed(0, 1)] == [1, 3]
    assert all(len(step["action"]) == 5 for e in episodes for step in e["actions"])
