import json
import math

import numpy as np
import pytest
from scipy.stats import chi2

from romannet.learning.exploration import (
    DecayingEpsilonGreedy,
    ExplorationSchedule,
    LossAdjustedExploration,
    choose_action,
    decaying_epsilon,
    lae_boltzmann,
)


def test_decaying_epsilon_follows_the_anchor_schedule():
    assert decaying_epsilon(0) == 0.5
    assert decaying_epsilon(1) == pytest.approx(0.5 * 0.99994)
    assert decaying_epsilon(10_000) == pytest.approx(0.5 * 0.99994**10_000)
    crossing = math.log(0.2) / math.log(0.99994)  # where 0.5 * 0.99994^t reaches the floor 0.1
    assert decaying_epsilon(math.floor(crossing)) > 0.1
    assert decaying_epsilon(math.ceil(crossing)) == 0.1
    assert decaying_epsilon(50_000) == 0.1
    with pytest.raises(ValueError):
        decaying_epsilon(-1)


@pytest.mark.parametrize("alpha", [1.0, 0.5, -2.0])
def test_lae_boltzmann_is_a_hyperbolic_tangent(alpha):
    sigma = 0.33
    for loss in np.linspace(-3.0, 3.0, 61):
        assert lae_boltzmann(loss, sigma, alpha) == pytest.approx(
            math.tanh(abs(alpha * loss) / (2 * sigma)), rel=1e-12, abs=1e-15
        )


def test_lae_boltzmann_range():
    assert lae_boltzmann(0.0, 0.33) == 0.0
    assert lae_boltzmann(1e9, 0.33) == 1.0
    with pytest.raises(ValueError):
        lae_boltzmann(1.0, 0.0)


def test_lae_defaults_and_update_rule():
    lae = LossAdjustedExploration()
    assert lae.epsilon == 0.5
    assert (lae.beta, lae.sigma, lae.alpha) == (0.25, 0.33, 1.0)
    losses = [0.2, 0.05, 0.4]
    epsilon = 0.5
    for k, loss in enumerate(losses, start=1):
        mean = sum(losses[:k]) / k
        epsilon = 0.25 * math.tanh(mean / (2 * 0.33)) + 0.75 * epsilon
        assert lae.update(loss) == pytest.approx(epsilon, rel=1e-12)
    assert lae.epsilon == pytest.approx(epsilon, rel=1e-12)


def test_lae_averages_only_the_last_window_losses():
    lae = LossAdjustedExploration(window=10)
    for _ in range(10):
        lae.update(100.0)
    for _ in range(10):
        lae.update(0.0)
    # the window now holds zeros only, so f = 0 and each step scales epsilon by (1 - beta)
    assert lae.state_dict()["losses"] == [0.0] * 10
    epsilon = lae.epsilon
    assert lae.update(0.0) == pytest.approx(0.75 * epsilon, rel=1e-12)


def test_lae_converges_to_the_boltzmann_value_of_a_constant_loss():
    lae = LossAdjustedExploration()
    for _ in range(200):
        lae.update(0.1)
    assert lae.epsilon == pytest.approx(lae_boltzmann(0.1, 0.33), rel=1e-9)


def test_lae_rejects_non_finite_losses_and_bad_parameters():
    with pytest.raises(ValueError):
        LossAdjustedExploration().update(math.nan)
    with pytest.raises(ValueError):
        LossAdjustedExploration(beta=1.0)
    with pytest.raises(ValueError):
        LossAdjustedExploration(epsilon=1.5)


@pytest.mark.parametrize("make", [LossAdjustedExploration, DecayingEpsilonGreedy])
def test_schedules_resume_exactly_from_a_json_checkpoint(make):
    schedule: ExplorationSchedule = make()
    rng = np.random.default_rng(3)
    for loss in rng.uniform(0.0, 1.0, 25):
        schedule.update(float(loss))
    restored: ExplorationSchedule = make()
    restored.load_state_dict(json.loads(json.dumps(schedule.state_dict())))
    assert restored.epsilon == schedule.epsilon
    for loss in rng.uniform(0.0, 1.0, 25):
        assert restored.update(float(loss)) == schedule.update(float(loss))


def test_decaying_epsilon_greedy_ignores_the_loss():
    schedule = DecayingEpsilonGreedy()
    assert schedule.epsilon == 0.5
    for t in range(1, 6):
        assert schedule.update(1e6 * t) == decaying_epsilon(t)
    assert schedule.state_dict()["iteration"] == 5
    with pytest.raises(ValueError):
        DecayingEpsilonGreedy(decay=1.5)


def test_choose_action_never_or_always_explores_at_the_extremes():
    rng = np.random.default_rng(0)
    candidates = ["a", "b", "c"]
    assert all(choose_action(candidates, "g", 0.0, rng) == ("g", False) for _ in range(500))
    for _ in range(500):
        action, explored = choose_action(candidates, "g", 1.0, rng)
        assert explored
        assert action in candidates


def test_choose_action_explores_with_probability_epsilon():
    rng = np.random.default_rng(1)
    epsilon, n = 0.3, 20_000
    explored = sum(choose_action([1, 2, 3], 0, epsilon, rng)[1] for _ in range(n))
    assert abs(explored / n - epsilon) < 5 * math.sqrt(epsilon * (1 - epsilon) / n)


def test_choose_action_explores_uniformly_among_candidates():
    rng = np.random.default_rng(2)
    k, n = 10, 20_000
    counts = np.zeros(k)
    for _ in range(n):
        action, _ = choose_action(list(range(k)), -1, 1.0, rng)
        counts[action] += 1
    expected = n / k
    statistic = float(((counts - expected) ** 2 / expected).sum())
    assert statistic < chi2.ppf(0.999, df=k - 1)


def test_choose_action_is_deterministic_under_a_seeded_rng():
    candidates = [(0, 1, 2), (3, 4, 5), (6, 7, 8)]

    def run(seed):
        rng = np.random.default_rng(seed)
        return [choose_action(candidates, (9, 9, 9), 0.5, rng) for _ in range(200)]

    assert run(7) == run(7)
    assert run(7) != run(8)


def test_choose_action_rejects_bad_inputs():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError):
        choose_action([], 0, 0.5, rng)
    with pytest.raises(ValueError):
        choose_action([1], 0, 1.5, rng)
