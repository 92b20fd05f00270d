import json

import numpy as np
import pytest
import torch

from romannet.cli import main
from romannet.config import load_config
from romannet.evaluation.factory import make_env, make_policy
from romannet.evaluation.policies import GreedyPolicy
from romannet.learning.checkpoint import load_checkpoint
from romannet.typed_config import override

TINY = ["--set", "model.channels=4", "--set", "env.rotations=4"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "run"
    assert main(["train", "--task", "block-stacking", "--goal-height", "2", "--iterations", "2", "--preset", "cpu",
                 "--out", str(out), *TINY, "--set", "learning.checkpoint_every=1"]) == 0  # checkpoints 1 and 2 kept
    return out


def _episode(policy, env, seed, steps=3):
    observation, info = env.reset(seed=seed)
    policy.reset(seed)
    actions = []
    for _ in range(steps):
        action = policy.act(observation, info)
        actions.append(action)
        observation, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    return actions


def _parameters_equal_trained(policy):
    """The learnable parameters as trained (batch norm's running statistics move at decisions in any case)."""
    return all(torch.equal(value, policy.weights[name]) for name, value in policy.model.named_parameters())


def test_the_greedy_policy_learns_within_a_trial_and_forgets_at_reset(run):
    config = load_config(str(run / "config.json"))
    env = make_env(config.task, config.sim, config.env)
    policy = GreedyPolicy.from_run(run, env)
    first = _episode(policy, env, seed=3)
    assert not _parameters_equal_trained(policy), "it learned"
    assert policy.learning_step.optimizer.state, "with momentum"
    _episode(policy, env, seed=8)
    assert _episode(policy, env, seed=3) == first, "a trial depends on its seed only"
    policy.reset(0)
    assert _parameters_equal_trained(policy)
    assert not policy.learning_step.optimizer.state, "a fresh optimiser"
    env.close()


def test_the_greedy_policy_rewards_progress_reversal_zero(run, monkeypatch):
    config = load_config(str(run / "config.json"))
    env = make_env(config.task, config.sim, config.env)
    policy = GreedyPolicy.from_run(run, env)
    labels = []
    monkeypatch.setattr(policy.learning_step, "learn", lambda *args: labels.append(args[-1]))
    observation, info = env.reset(seed=3)
    policy.reset(3)
    policy.act(observation, {**info, "progress": 1.0})
    policy.act(observation, {**info, "sub_task_success": True, "progress": 0.5})
    assert labels == [0.0], "the previous action took P from 1 to 0.5: no reward, and no future term (eta = 0)"
    env.close()


def test_evaluation_without_learning_keeps_the_weights(run):
    config = load_config(str(run / "config.json"))
    config = override(config, "learning.learn_while_evaluating=false")
    env = make_env(config.task, config.sim, config.env)
    policy = GreedyPolicy.from_run(run, env, config.learning)
    _episode(policy, env, seed=3)
    assert _parameters_equal_trained(policy)
    assert np.isfinite(policy.last_q["pick"].numpy()).all()
    env.close()


def test_evaluate_with_fixed_weights_from_the_command_line(run, tmp_path, capsys):
    out = tmp_path / "ev"
    assert main(["evaluate", "--task", "block-stacking", "--goal-height", "2", "--policy", str(run), "--runs", "1",
                 "--set", "learning.learn_while_evaluating=false", "--out", str(out), "--json"]) == 0
    saved = json.loads((out / "config.json").read_text())
    assert saved["learning"]["learn_while_evaluating"] is False
    config = load_config(str(out / "config.json"))
    env = make_env(config.task, config.sim, config.env)
    policy = make_policy(str(run), env, config)
    assert policy.learning.learn_while_evaluating is False
    _episode(policy, env, seed=3)
    assert _parameters_equal_trained(policy)
    env.close()


def test_the_greedy_policy_of_a_kept_checkpoint_has_its_weights(run):
    config = load_config(str(run / "config.json"))
    env = make_env(config.task, config.sim, config.env)
    for iteration in (None, 1):
        policy = make_policy(str(run), env, config, checkpoint=iteration)
        expected = load_checkpoint(run, iteration=iteration)
        assert policy.iteration == expected.iteration == (iteration or 2)
        assert all(torch.equal(value, expected.model[name]) for name, value in policy.weights.items())
    env.close()
