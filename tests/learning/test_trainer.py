import dataclasses
import json
import math

import numpy as np
import pytest
import torch

from romannet.config import load_config
from romannet.envs import ManipulationEnv
from romannet.evaluation.policies import GreedyPolicy
from romannet.learning.config import LearningConfig, ModelConfig
from romannet.learning.step import action_reward
from romannet.learning.trainer import LOG_NAME, Trainer
from romannet.sim.actions import PixelAction
from romannet.tasks import make_task

SMALL_MODEL = ModelConfig(channels=4, dropout=0.1)


def make_trainer(tmp_path, method="pac-romannet", use_prev_q=True, precision="float32", **learning):
    sim = load_config("cpu").sim
    env = ManipulationEnv(make_task("block-stacking", goal_height=2), sim=sim, rotations=4)
    config = LearningConfig(method=method, checkpoint_every=1000, replay_capacity=50, **learning)
    return Trainer(env, dataclasses.replace(SMALL_MODEL, use_prev_q=use_prev_q, precision=precision), config, tmp_path)


def test_rewards_follow_the_method():
    tpg = LearningConfig()
    assert action_reward(tpg, "push", True, 0.5, 0.5) == pytest.approx(0.5 * 0.5), "W(push) X P"
    assert action_reward(tpg, "place", True, 1.0, 0.5) == pytest.approx(1.0)
    assert action_reward(tpg, "pick", False, 1.0, 1.0) == 0.0
    assert action_reward(tpg, "pick", True, 0.5, 1.0) == 0.0, "progress reversal earns nothing"
    baseline = LearningConfig(method="baseline")
    assert action_reward(baseline, "push", True, 0.0, 0.0) == 1.0, "the baseline's reward is X alone"
    assert action_reward(baseline, "pick", True, 0.5, 1.0) == 1.0, "and blind to reversal"


def test_the_label_bootstraps_only_after_a_positive_reward(tmp_path):
    step = make_trainer(tmp_path).learning_step
    gamma = step.learning.gamma
    assert step.label(0.5, 2.0) == pytest.approx(0.5 + gamma * 2.0), "eq. 2: eta = 1 after a positive reward"
    assert step.label(0.0, 2.0) == 0.0, "eta = 0: no future term"
    assert step.label(0.5, -10.0) == 0.0, "never below 0"


def test_label_region_tpg_spreads_along_the_gripper_and_baseline_is_one_pixel(tmp_path):
    step = make_trainer(tmp_path).learning_step
    label_map, mask = step.label_region(0.8, PixelAction("pick", 0, 30, 30))  # theta 0: gripper x along +columns
    assert label_map.shape == mask.shape == (64, 64) and label_map.dtype == np.float32 and mask.dtype == bool
    assert label_map[30, 30] == pytest.approx(0.8)
    sigma_x, sigma_y = step.sigmas_px
    assert sigma_x == pytest.approx(2 * sigma_y)
    assert label_map[30, 31] == pytest.approx(0.8 * math.exp(-0.5 / sigma_x**2), rel=1e-4)
    assert label_map[31, 30] == pytest.approx(0.8 * math.exp(-0.5 / sigma_y**2), rel=1e-4)
    cols = np.flatnonzero(mask[30])
    rows = np.flatnonzero(mask[:, 30])
    assert len(cols) > len(rows), "the labelled region is longer along the gripper's x axis"
    _, turned = step.label_region(0.8, PixelAction("pick", 1, 30, 30))  # theta 90 deg (4 rotations)
    assert len(np.flatnonzero(turned[:, 30])) == len(cols)
    baseline = make_trainer(tmp_path / "b", method="baseline").learning_step
    label_map, mask = baseline.label_region(1.0, PixelAction("pick", 0, 3, 4))
    assert mask.sum() == 1 and mask[3, 4] and label_map[3, 4] == 1.0


def test_previous_action_q_input_starts_at_zero_and_follows_the_executed_map(tmp_path):
    trainer = make_trainer(tmp_path)
    trainer.rollout.start_trial(0)
    agent = trainer.agent
    assert agent.prev_q is None
    row = trainer.step()
    assert agent.pending is not None and not agent.pending.prev_q.any(), "zeros at the start of a trial"
    assert agent.prev_q is not None and agent.prev_q.shape == (64, 64)
    assert row["prediction"] == pytest.approx(float(agent.prev_q[row["row"], row["col"]]), abs=1e-5)


def test_an_iteration_that_reverses_progress_is_rewarded_zero(tmp_path, monkeypatch):
    trainer = make_trainer(tmp_path)
    trainer.rollout.start_trial(0)
    assert trainer.rollout.info["progress"] == 0.5, "P of the starting scene: one cube of a stack of 2"
    real_step = trainer.env.step

    def stack_taken_apart(action):
        observation, reward, terminated, truncated, info = real_step(action)
        return observation, reward, terminated, truncated, {**info, "sub_task_success": True, "progress": 0.25}

    monkeypatch.setattr(trainer.env, "step", stack_taken_apart)
    row = trainer.step()
    assert row["X"] and row["P"] == 0.25 and row["reward"] == 0.0, "P fell from the starting scene's 0.5"
    assert trainer.agent.progress == 0.25, "the next iteration compares with this state's P"


def test_only_the_allowed_networks_run(tmp_path, monkeypatch):
    trainer = make_trainer(tmp_path)
    trainer.rollout.start_trial(0)
    calls = []
    for name, net in trainer.model.nets.items():
        net.register_forward_hook(lambda *_, name=name: calls.append(name))
    trainer.step()
    assert calls == ["push", "pick"], "nothing is placed while the gripper is empty"


@pytest.mark.parametrize("precision", ["float32", "float16"])  # float16: its grad scaler's state resumes too
def test_resume_continues_exactly_like_an_uninterrupted_run(tmp_path, precision):
    straight = make_trainer(tmp_path / "straight", precision=precision)
    straight.run(8)
    first = make_trainer(tmp_path / "resumed", precision=precision)
    first.run(4)
    second = make_trainer(tmp_path / "resumed", precision=precision)
    second.resume()
    assert second.iteration == 4
    second.run(8)
    for key, value in straight.model.state_dict().items():
        assert torch.equal(value, second.model.state_dict()[key]), key
    rows_a = (tmp_path / "straight" / LOG_NAME).read_text().splitlines()
    rows_b = (tmp_path / "resumed" / LOG_NAME).read_text().splitlines()
    assert len(rows_a) == len(rows_b) == 8
    assert [json.loads(r) for r in rows_a] == [json.loads(r) for r in rows_b]


def test_the_loss_falls_on_a_short_run(tmp_path):
    trainer = make_trainer(tmp_path, method="baseline", learning_rate=1e-3)
    trainer.run(30)
    losses = [json.loads(r)["loss"] for r in (tmp_path / LOG_NAME).read_text().splitlines()]
    losses = [loss for loss in losses if loss is not None]
    assert np.mean(losses[-10:]) < np.mean(losses[:10])


def test_no_prev_q_builds_four_channel_networks(tmp_path):
    trainer = make_trainer(tmp_path, use_prev_q=False)
    assert trainer.model.in_channels == 4
    trainer.run(2)


@pytest.mark.parametrize(("option", "attribute"), [
    ("failure_memory", "remembers_failures"), ("pick_clearance", "clears_picks")])
def test_an_in_training_option_false_leaves_its_setting_to_the_evaluation(tmp_path, option, attribute):
    trainer = make_trainer(tmp_path, **{option: True, f"{option}_in_training": False})
    assert not getattr(trainer.agent, attribute)
    policy = GreedyPolicy(trainer.env, SMALL_MODEL, trainer.model.state_dict(), trainer.learning)
    assert getattr(policy.agent, attribute), "the evaluation's greedy trials keep it"
    assert getattr(make_trainer(tmp_path / "both", **{option: True}).agent, attribute)


def test_ctrl_c_saves_a_checkpoint_and_stops(tmp_path, check_ctrl_c):
    check_ctrl_c(make_trainer(tmp_path), tmp_path)
