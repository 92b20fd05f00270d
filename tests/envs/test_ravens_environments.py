import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from romannet.config import load_config
from romannet.envs import ENV_IDS, ManipulationEnv
from romannet.envs.policies import make_scripted_policy
from romannet.errors import RomannetError
from romannet.tasks import TASKS

RAVENS = ["place-red-in-green", "stack-block-pyramid"]


@pytest.mark.parametrize("task", RAVENS)
def test_passes_the_gymnasium_checker(ravens_sim, task):
    env = ManipulationEnv(task, sim=ravens_sim, rotations=18)
    check_env(env, skip_render_check=True)
    env.close()


def test_every_task_is_registered_under_its_camel_case_name():
    assert set(ENV_IDS) == set(TASKS)
    assert ENV_IDS["place-red-in-green"] == "romannet/PlaceRedInGreen-v0"
    assert ENV_IDS["stack-block-pyramid"] == "romannet/StackBlockPyramid-v0"
    assert ENV_IDS["block-stacking"] == "romannet/BlockStacking-v0"
    assert set(ENV_IDS.values()) <= set(gymnasium.registry)


def test_without_a_workbench_a_ravens_env_uses_the_ravens_one():
    env = gymnasium.make("romannet/PlaceRedInGreen-v0", rotations=36)
    assert env.observation_space["height"].shape == (320, 160)
    assert env.action_space.nvec.tolist() == [3, 36, 320, 160]
    env.close()


def test_the_ravens_presets_give_their_workbench_and_rotations():
    env = gymnasium.make("romannet/StackBlockPyramid-v0", preset="ravens-cpu")
    assert env.unwrapped.bench.config == load_config("ravens-cpu", [("task.name", "stack-block-pyramid")]).sim
    assert env.action_space.nvec.tolist() == [3, 18, 160, 80]
    env.close()
    env = gymnasium.make("romannet/StackBlockPyramid-v0", preset="ravens", rotations=4)
    assert env.action_space.nvec.tolist() == [3, 4, 320, 160]
    env.close()
    with pytest.raises(RomannetError, match="preset 'cpu' is not made for task 'stack-block-pyramid'"):
        gymnasium.make("romannet/StackBlockPyramid-v0", preset="cpu")


def test_oracle_steps_reward_the_increment_and_end_above_0_99(ravens_sim):
    env = ManipulationEnv("stack-block-pyramid", sim=ravens_sim, rotations=18)
    policy = make_scripted_policy("oracle", env)
    observation, info = env.reset(seed=5)
    assert observation["height"].shape == (160, 80) and observation["holding"] == 0
    assert info["total_reward"] == 0.0 and info["allowed_primitives"] == ("pick",)
    rewards, terminated, truncated = [], False, False
    while not (terminated or truncated):
        action = policy.act(observation, info)
        assert action.primitive == ("place" if observation["holding"] else "pick"), "pick, then place"
        observation, reward, terminated, truncated, info = env.step(action)
        rewards.append(reward)
        assert info["total_reward"] == pytest.approx(sum(rewards))
    assert terminated and not truncated and len(rewards) == 12
    assert info["total_reward"] > 0.99 and rewards[0::2] == [0.0] * 6
    env.close()


def test_truncated_after_max_steps_pairs_and_a_push_is_a_failed_action(ravens_sim):
    env = ManipulationEnv("place-red-in-green", sim=ravens_sim, rotations=18)
    env.task.max_steps = 2
    env.reset(seed=0)
    _, reward, terminated, truncated, info = env.step(np.array([0, 0, 0, 0]))
    assert not info["executed"] and reward == 0.0 and not truncated
    for step in range(2):  # picks on the empty table corner: two pairs without a place
        _, reward, terminated, truncated, info = env.step(np.array([1, 0, 0, 0]))
        assert not info["sub_task_success"] and reward == 0.0
        assert truncated == (step == 1) and not terminated
    assert info["step_cap"] and not info["cutoff"]
    env.close()


def test_failed_actions_do_not_end_an_episode_before_its_max_steps(ravens_sim):
    env = ManipulationEnv("place-red-in-green", sim=ravens_sim, rotations=18)  # max steps: 10 pairs
    env.reset(seed=0)
    _, _, _, truncated, info = env.step(np.array([2, 0, 0, 0]))  # a place with nothing held: failed, not a pair
    assert not truncated
    for pick in range(10):  # picks on the empty table corner
        _, _, terminated, truncated, info = env.step(np.array([1, 0, 0, 0]))
        assert info["consecutive_failures"] == pick + 2 and not terminated
        assert truncated == (pick == 9)
    assert info["step_cap"] and not info["cutoff"]
    env.close()
