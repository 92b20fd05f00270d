import math

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from romannet.config import load_config
from romannet.envs import ENV_IDS, ManipulationEnv
from romannet.envs.policies import OraclePolicy, RandomPolicy, make_scripted_policy
from romannet.errors import RomannetError
from romannet.sim.actions import PixelAction
from romannet.tasks import make_task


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
    masks = [info.pop("action_mask") for info in infos]  # an array: == on it compares element by element
    assert infos[0] == infos[1] and infos[0]["primitive"] == "pick" and np.array_equal(*masks)


def test_a_preset_gives_the_workbench_and_rotations_that_the_command_line_builds(fine_sim):
    env = gymnasium.make("romannet/BlockStacking-v0", preset="cpu", goal_height=2)
    assert env.unwrapped.bench.config == load_config("cpu", [("task.name", "block-stacking")]).sim
    assert env.action_space.nvec.tolist() == [3, 8, 64, 64]
    assert env.unwrapped.task.goal_height == 2
    env.close()
    explicit = gymnasium.make("romannet/BlockStacking-v0", preset="cpu", sim=fine_sim, rotations=4)
    assert explicit.action_space.nvec.tolist() == [3, 4, 224, 224]  # sim= and rotations= win over the preset
    explicit.close()
    default = gymnasium.make("romannet/BlockStacking-v0")
    assert default.action_space.nvec.tolist() == [3, 18, 224, 224]  # no preset: the task's workbench, 18
    default.close()
    with pytest.raises(RomannetError, match="preset 'ravens-cpu' is not made for task 'block-stacking'"):
        gymnasium.make("romannet/BlockStacking-v0", preset="ravens-cpu")


def test_an_unknown_keyword_is_a_one_line_type_error_naming_it_and_the_known_ones():
    with pytest.raises(TypeError) as caught:
        gymnasium.make("romannet/BlockStacking-v0", preset="cpu", frameskip=4)
    message = str(caught.value)
    assert "\n" not in message and "unexpected keyword argument 'frameskip'" in message  # what TorchRL looks for
    assert "preset" in message and "rotations" in message and "goal_height" in message
    with pytest.raises(TypeError, match="'objects', 'goal'"):
        ManipulationEnv("block-stacking", objects=3, goal=2)  # clutter's option is not block stacking's
    with pytest.raises(TypeError, match="unexpected keyword argument 'goal_height'"):
        ManipulationEnv(make_task("block-stacking"), goal_height=2)  # a task already built takes no options
    with pytest.raises(RomannetError, match="goal height must be between 2 and 5"):
        ManipulationEnv("block-stacking", goal_height=9)  # a known option's bad value stays a one-line error


def test_action_masks_allow_the_primitives_the_state_allows_in_the_multidiscrete_layout(cpu_sim):
    env = gymnasium.make("romannet/BlockStacking-v0", sim=cpu_sim, rotations=8, goal_height=2)
    observation, info = env.reset(seed=3)
    mask = info["action_mask"]
    assert mask.dtype == bool and mask.shape == (3 + 8 + 64 + 64,)
    assert mask[:3].tolist() == [True, True, False] and mask[3:].all()  # push, pick; nothing held to place
    assert np.array_equal(env.unwrapped.action_masks(), mask)
    action = OraclePolicy(env.unwrapped).act(observation, info)
    _, _, _, _, info = env.step(action)
    assert info["sub_task_success"] and info["allowed_primitives"] == ("place",)  # the oracle's pick holds a cube
    assert info["action_mask"][:3].tolist() == [False, False, True] and info["action_mask"][3:].all()
    assert np.array_equal(env.unwrapped.action_masks(), info["action_mask"])
    env.close()


def test_a_half_turn_pick_executes_the_grasp_its_rotation_names(cpu_sim):
    env = ManipulationEnv("block-stacking", sim=cpu_sim, rotations=8, goal_height=2, pick_span="half")
    observation, info = env.reset(seed=3)
    action = OraclePolicy(env).act(observation, info)
    assert action.primitive == "pick"
    executed = []
    real_pick = env.bench.pick
    env.bench.pick = lambda x, y, theta: executed.append(theta) or real_pick(x, y, theta)
    *_, info = env.step(action)
    assert executed == [pytest.approx(action.rotation * math.pi / 8)] == [pytest.approx(info["pose"][2])]
    assert info["sub_task_success"], "the oracle's grasp, snapped to the half-turn grid, lifts the cube"
    env.close()
    with pytest.raises(RomannetError, match="pick_span must be 'full' or 'half'"):
        ManipulationEnv("block-stacking", sim=cpu_sim, rotations=8, goal_height=2, pick_span="quarter")
