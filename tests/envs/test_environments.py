import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from romannet.envs import ENV_IDS, ManipulationEnv
from romannet.envs.policies import OraclePolicy, RandomPolicy, make_scripted_policy
from romannet.errors import RomannetError
from romannet.sim.actions import PixelAction


@pytest.mark.parametrize("task", ["clutter-removal", "challenging-arrangements", "block-stacking"])
def test_passes_the_gymnasium_checker(cpu_sim, task):
    options = {"clutter-removal": {"objects": 4}, "block-stacking": {"goal_height": 2}}.get(task, {})
    env = ManipulationEnv(task, sim=cpu_sim, rotations=8, **options)
    check_env(env, skip_render_check=True)
    env.close()


def test_registered_ids_make_environments(cpu_sim):
    assert set(ENV_IDS.values()) <= set(gymnasium.registry)
    env = gymnasium.make("romannet/BlockStacking-v0", sim=cpu_sim, rotations=8, goal_height=2)
    observation, info = env.reset(seed=1)
    assert observation["height"].shape == (64, 64) and observation["color"].dtype == np.uint8
    assert info["ideal_actions"] == 2 and info["case"] == "stack-2"
    env.close()


def test_a_disallowed_primitive_is_a_failed_action_and_ten_end_the_trial(cpu_sim):
    env = ManipulationEnv("block-stacking", sim=cpu_sim, rotations=8, goal_height=2)
    env.reset(seed=0)
    for step in range(10):
        _, reward, terminated, truncated, info = env.step(np.array([2, 0, 10, 10]))  # place with nothing held
        assert reward == 0.0 and not info["executed"] and "not allowed" in info["outcome"]
        assert info["consecutive_failures"] == step + 1
        assert truncated == (step == 9) and not terminated
    assert info["cutoff"]
    env.close()


def test_oracle_policy_completes_and_random_policy_acts_legally(cpu_sim):
    env = ManipulationEnv("block-stacking", sim=cpu_sim, rotations=8, goal_height=2)
    policy = OraclePolicy(env)
    observation, info = env.reset(seed=3)
    terminated = truncated = False
    steps = 0
    while not (terminated or truncated):
        observation, _, terminated, truncated, info = env.step(policy.act(observation, info))
        steps += 1
    assert terminated and steps == 2 and info["successful_picks"] == 1
    random_policy = RandomPolicy(env)
    random_policy.reset(0)
    observation, info = env.reset(seed=3)
    action = random_policy.act(observation, info)
    assert env.action_space.contains(action.to_array()) and action.primitive in ("push", "pick")
    with pytest.raises(RomannetError, match="unknown policy"):
        make_scripted_policy("expert", env)
    env.close()


def test_world_and_pixel_actions_round_trip(cpu_sim):
    env = ManipulationEnv("clutter-removal", sim=cpu_sim, rotations=8, objects=1)
    action = PixelAction.from_array(np.array([1, 3, 20, 41]))
    assert env.action_grid.nearest(env.action_grid.world(action)) == action
    env.close()


def test_the_environment_takes_a_pixel_action_or_its_array_form(cpu_sim):
    infos = []
    for action in (PixelAction("pick", 3, 20, 41), np.array([1, 3, 20, 41])):
        env = ManipulationEnv("clutter-removal", sim=cpu_sim, rotations=8, objects=1)
        env.reset(seed=2)
        infos.append(env.step(action)[-1])
        env.close()
    assert infos[0] == infos[1] and infos[0]["primitive"] == "pick"
