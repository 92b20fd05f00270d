import numpy as np
import pytest
import torch

from romannet.config import load_config
from romannet.envs import ManipulationEnv
from romannet.learning.agent import (
    Agent,
    Rollout,
    build_model,
    clear_picks,
    decide,
    forget_failures,
    make_exploration,
    object_mask,
)
from romannet.learning.config import LearningConfig, ModelConfig
from romannet.models import greedy_action
from romannet.sim.actions import PixelAction
from romannet.tasks import make_task


@pytest.fixture(scope="module")
def env():
    environment = ManipulationEnv(make_task("block-stacking", goal_height=2), sim=load_config("cpu").sim, rotations=4)
    yield environment
    environment.close()


def _agent(env, exploration=None, rng=None):
    torch.manual_seed(0)
    handed = []
    agent = Agent(build_model(ModelConfig(channels=4), env), LearningConfig(), lambda p, q: handed.append((p, q)),
                  exploration, rng)
    return agent, handed


def test_without_exploration_the_agent_is_greedy_over_the_allowed_networks(env):
    agent, handed = _agent(env)
    observation, info = env.reset(seed=1)
    decision = agent.act(observation, info)
    q_maps = decide(agent.model, observation, None, info["allowed_primitives"])
    assert set(q_maps) == {"push", "pick"}, "nothing is placed while the gripper is empty"
    greedy = greedy_action(q_maps)
    assert isinstance(decision.action, PixelAction) and decision.action == greedy.action
    assert decision.q == pytest.approx(greedy.q) and not decision.explored and decision.epsilon == 0.0
    assert handed == [] and decision.learned is None, "nothing to learn on at a trial's start"
    assert agent.pending.action == decision.action and not agent.pending.prev_q.any()
    chosen = decision.action
    assert np.array_equal(agent.prev_q, agent.last_q[chosen.primitive][chosen.rotation].numpy())


def test_each_transition_is_rewarded_then_handed_on_with_the_next_greedy_q_and_0_at_the_end(env):
    agent, handed = _agent(env)
    observation, info = env.reset(seed=2)
    first = agent.act(observation, info)
    observation, _, _, _, info = env.step(first.action)
    reward = agent.reward(info)
    assert agent.pending.reward == reward and agent.pending.success == info["sub_task_success"]
    second = agent.act(observation, info)
    (pending, next_q), = handed
    assert pending.action == first.action and next_q == pytest.approx(greedy_action(agent.last_q).q)
    assert agent.pending.action == second.action
    agent.end_trial()
    assert handed[-1][0].action == second.action and handed[-1][1] == 0.0 and agent.pending is None


def test_progress_reversal_earns_nothing_and_p_is_taken_from_the_trials_first_state(env):
    agent, _ = _agent(env)
    observation, info = env.reset(seed=3)
    agent.act(observation, {**info, "progress": 1.0})
    assert agent.progress == 1.0
    assert agent.reward({**info, "sub_task_success": True, "progress": 0.5}) == 0.0
    assert agent.progress == 0.5


def test_exploring_draws_among_the_top_k_of_every_network(env):
    learning = LearningConfig(initial_epsilon=1.0, method="tpg", epsilon_floor=1.0)
    agent, _ = _agent(env, make_exploration(learning), np.random.default_rng(0))
    agent.learning = learning
    observation, info = env.reset(seed=4)
    primitives = {agent.act(observation, info).action.primitive for _ in range(40)}
    assert primitives == {"push", "pick"}


def test_a_rollout_rebuilds_a_trial_from_its_actions(env):
    agent, _ = _agent(env)
    rollout = Rollout(env, agent, lambda trial: 100 + trial)
    rollout.prepare()
    rows = [rollout.step(i) for i in range(2)]
    assert [row["iteration"] for row in rows] == [0, 1] and not rows[-1]["trial_end"]
    first = PixelAction(rows[0]["primitive"], rows[0]["rotation"], rows[0]["row"], rows[0]["col"])
    assert rollout.trial_actions[0] == first.to_array().tolist()
    height = rollout.observation["height"].copy()
    actions, trial = [list(a) for a in rollout.trial_actions], rollout.trial
    again = Rollout(env, _agent(env)[0], lambda trial: 100 + trial)
    again.rebuild(trial, actions)
    assert np.array_equal(again.observation["height"], height) and again.trial_actions == actions


def test_the_object_mask_keeps_the_cells_near_objects_and_everything_on_an_empty_table():
    height = np.zeros((20, 20), np.float32)
    assert object_mask(height, 0.01, 0.01, 0.02).all(), "an empty table: every cell"
    height[10, 10] = 0.05
    mask = object_mask(height, 0.01, 0.01, 0.02)
    assert mask[10, 10] and mask[10, 12] and mask[8, 10] and not mask[10, 13] and not mask[12, 12]
    assert mask.sum() == 13, "a disk of radius 2 cells"
    assert object_mask(height, 0.01, 0.01, 0.0).sum() == 1


def test_clear_picks_bar_the_yaws_whose_fingers_land_on_a_neighbour_and_the_bare_table():
    resolution, half_turn = 0.007, np.arange(8) * np.pi / 8
    height = np.zeros((64, 64), np.float32)
    height[30:37, 30:37] = 0.05  # a 5 cm cube around cell (33, 33)
    alone = clear_picks(height, resolution, half_turn)
    assert alone[:, 33, 33].all(), "a lone cube: every yaw"
    assert not alone[:, 10, 10].any(), "nothing between the jaws on the bare table"
    height[30:37, 40:44] = 0.05  # a neighbour 3 cells (2.1 cm) along +x (columns)
    beside = clear_picks(height, resolution, half_turn)
    assert not beside[0, 33, 33], "jaws closing along x: the far finger lands on the neighbour"
    assert beside[4, 33, 33], "along y: both fingers reach the table"
    height[33, 33] = 0.09  # the pick cell stands above the neighbour by more than the fingers go down
    assert clear_picks(height, resolution, half_turn)[0, 33, 33]


def test_a_clearance_margin_bars_the_off_centre_picks_of_a_block():
    resolution, half_turn = 0.007, np.arange(8) * np.pi / 8
    height = np.zeros((64, 64), np.float32)
    height[30:37, 30:37] = 0.05  # a 5 cm cube around cell (33, 33)
    assert clear_picks(height, resolution, half_turn)[0, 33, 35], "2 cells (1.4 cm) off centre, the jaws reach"
    kept = clear_picks(height, resolution, half_turn, margin=0.014)
    assert not kept[0, 33, 35], "the block's far edge within 1.4 cm of that side's finger"
    assert kept[0, 33, 33] and kept[4, 33, 33], "the centred picks keep the margin"


def test_on_object_bars_the_clear_picks_centred_on_the_table():
    resolution, half_turn = 0.007, np.arange(8) * np.pi / 8
    height = np.zeros((64, 64), np.float32)
    height[30:37, 30:33] = 0.05  # a block 3 cells (2.1 cm) wide along x
    beside = (33, 34)  # the table a cell off its side: jaws closing along x still hold the block between them
    assert clear_picks(height, resolution, half_turn)[0, beside[0], beside[1]]
    on_object = clear_picks(height, resolution, half_turn, on_object=True)
    assert not on_object[:, beside[0], beside[1]].any() and on_object[0, 33, 31]


def test_with_pick_clearance_no_blocked_pick_is_chosen_while_a_clear_one_exists(env):
    learning = LearningConfig(pick_clearance=True, initial_epsilon=1.0, method="tpg", epsilon_floor=1.0)
    torch.manual_seed(0)
    agent = Agent(build_model(ModelConfig(channels=4), env), learning, lambda p, q: None,
                  make_exploration(learning), np.random.default_rng(0), env.action_grid.grid.resolution)
    observation, info = env.reset(seed=5)
    clear = clear_picks(observation["height"], env.action_grid.grid.resolution, agent.model.angles_of("pick").numpy())
    assert 0 < clear.sum() < clear.size
    picks = [decision.action for decision in (agent.act(observation, info) for _ in range(40))
             if decision.action.primitive == "pick"]
    assert picks and all(clear[pick.rotation, pick.row, pick.col] for pick in picks)
    unchanged = {"pick": torch.zeros(clear.shape)}
    assert agent.clear_of_obstacles(unchanged, np.zeros(clear.shape[1:], np.float32)) is unchanged, (
        "no clear pick (an empty table): the maps as they are")


@pytest.mark.parametrize(("in_training", "training", "clears"), [
    (True, True, True), (False, True, False), (False, False, True)])
def test_the_pick_clearance_in_training_option_drops_it_from_training_trials_only(env, in_training, training, clears):
    learning = LearningConfig(pick_clearance=True, pick_clearance_in_training=in_training)
    torch.manual_seed(0)
    model = build_model(ModelConfig(channels=4, use_prev_q=False), env)
    agent = Agent(model, learning, lambda p, q: None, resolution=env.action_grid.grid.resolution, training=training)
    observation, info = env.reset(seed=0)
    clear = clear_picks(observation["height"], env.action_grid.grid.resolution, model.angles_of("pick").numpy())
    unmasked = greedy_action(decide(model, observation, None, info["allowed_primitives"])).action
    assert unmasked.primitive == "pick" and not clear[unmasked.rotation, unmasked.row, unmasked.col], (
        "the scene's greedy pick is blocked")
    chosen = agent.act(observation, info).action
    assert agent.clears_picks == clears
    assert (chosen == unmasked) != clears
    assert not clears or clear[chosen.rotation, chosen.row, chosen.col] or chosen.primitive == "push"


def test_with_the_object_mask_every_choice_and_the_bootstrap_keep_near_objects(env):
    learning = LearningConfig(action_mask="objects", initial_epsilon=1.0, method="tpg", epsilon_floor=1.0)
    torch.manual_seed(0)
    handed = []
    agent = Agent(build_model(ModelConfig(channels=4), env), learning, lambda p, q: handed.append(q),
                  make_exploration(learning), np.random.default_rng(0), env.action_grid.grid.resolution)
    observation, info = env.reset(seed=5)
    mask = object_mask(observation["height"], env.action_grid.grid.resolution, 0.01, 0.02)
    assert 0 < mask.sum() < mask.size
    for _ in range(30):
        decision = agent.act(observation, info)
        assert decision.explored and mask[decision.action.row, decision.action.col]
    kept = {p: torch.where(torch.from_numpy(mask), q, torch.tensor(float("-inf"))) for p, q in agent.last_q.items()}
    assert handed[-1] == pytest.approx(greedy_action(kept).q), "eq. 2 bootstraps with the best allowed action"
    with pytest.raises(ValueError, match="resolution"):
        Agent(agent.model, learning, lambda p, q: None)


def test_the_failure_memory_bars_a_failed_action_and_its_neighbours_until_a_success(env):
    learning = LearningConfig(failure_memory=True, memory_radius_m=0.02)
    torch.manual_seed(0)
    agent = Agent(build_model(ModelConfig(channels=4), env), learning, lambda p, q: None,
                  resolution=env.action_grid.grid.resolution)
    observation, info = env.reset(seed=6)
    first = agent.act(observation, info).action
    agent.reward({**info, "sub_task_success": False})
    second = agent.act(observation, info).action
    radius = int(0.02 / env.action_grid.grid.resolution)
    assert (second.primitive, second.rotation) != (first.primitive, first.rotation) or (
        (second.row - first.row) ** 2 + (second.col - first.col) ** 2 > radius**2), "not the failed one, nor near it"
    agent.reward({**info, "sub_task_success": True})
    assert agent.failed == []
    unbarred = greedy_action(decide(agent.model, observation, agent.prev_q, info["allowed_primitives"]))
    assert agent.act(observation, info).action == unbarred.action, "after a success the memory is clear"
    agent.start_trial()
    assert agent.failed == []


@pytest.mark.parametrize(("in_training", "training", "remembers"), [
    (True, True, True), (False, True, False), (False, False, True)])
def test_the_failure_memory_in_training_option_drops_it_from_training_trials_only(env, in_training, training,
                                                                                   remembers):
    learning = LearningConfig(failure_memory=True, failure_memory_in_training=in_training)
    torch.manual_seed(0)
    model = build_model(ModelConfig(channels=4, use_prev_q=False), env)  # the same scene, the same Q maps
    agent = Agent(model, learning, lambda p, q: None, resolution=env.action_grid.grid.resolution, training=training)
    observation, info = env.reset(seed=6)
    first = agent.act(observation, info).action
    agent.reward({**info, "sub_task_success": False})
    assert agent.remembers_failures == remembers
    unbarred = greedy_action(decide(agent.model, observation, agent.prev_q, info["allowed_primitives"]))
    assert unbarred.action == first, "the failed action is the greedy one again"
    assert (agent.act(observation, info).action == first) != remembers


def test_forgetting_every_choice_of_a_primitive_leaves_its_maps_alone():
    q = {"pick": torch.zeros(1, 2, 2), "push": torch.zeros(1, 2, 2)}
    kept = forget_failures(q, [PixelAction("pick", 0, 0, 0)], radius_cells=3)
    assert torch.equal(kept["pick"], q["pick"]) and kept["push"] is q["push"]
    barred = forget_failures(q, [PixelAction("pick", 0, 0, 0)], radius_cells=0)["pick"]
    assert barred[0, 0, 0] == float("-inf") and torch.isfinite(barred[0]).sum() == 3
