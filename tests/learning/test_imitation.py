import json
import math

import numpy as np
import pytest
import torch

from romannet.errors import RomannetError
from romannet.learning.config import ImitationConfig, ModelConfig
from romannet.learning.demos import DemoFolder, record_demos
from romannet.learning.imitation import (
    ImitationTrainer,
    PickPlaceSample,
    labels,
    pick_place_sample,
    pick_place_steps,
    pick_q_input,
    pixel_cross_entropy,
    translate,
)
from romannet.learning.policy import PickPlacePolicy
from romannet.learning.runs import LOG_NAME

MODEL = ModelConfig(channels=4, dropout=0.0)


def make_demos(synthetic, folder, episodes):
    make_env, oracle = synthetic
    env = make_env()
    demos = DemoFolder.create_or_continue(folder, "synthetic", "train", {"task": {"name": "synthetic"}}, env)
    record_demos(env, oracle(env), demos, episodes)
    return demos


def test_the_loss_is_softmax_cross_entropy_over_every_rotation_and_pixel():
    logits = torch.tensor([[[0.0, 1.0], [2.0, 0.0]], [[0.0, 0.0], [0.0, 3.0]]])  # (R=2, H=2, W=2)
    expected = math.log(sum(math.exp(v) for v in (0, 1, 2, 0, 0, 0, 0, 3))) - 2.0
    assert float(pixel_cross_entropy(logits, 0, 1, 0)) == pytest.approx(expected)
    assert float(pixel_cross_entropy(logits, 1, 1, 1)) == pytest.approx(expected - 1.0)
    uniform = torch.zeros(3, 4, 5)
    assert float(pixel_cross_entropy(uniform, 2, 3, 4)) == pytest.approx(math.log(60))


def test_the_place_is_conditioned_on_the_pick_map_rescaled_to_peak_one():
    q = torch.tensor([[0.0, -1.0], [2.0, 1.0]], requires_grad=True)
    out = pick_q_input(q)
    assert not out.requires_grad
    np.testing.assert_allclose(out.numpy(), np.exp([[-2.0, -3.0], [0.0, -1.0]]), rtol=1e-6)


def test_labels_take_the_place_relative_to_the_pick_unless_the_pick_is_rotated():
    sample = PickPlaceSample(np.zeros((4, 4, 3), np.uint8), np.zeros((4, 4), np.float32), (3, 1, 2), (1, 0, 3))
    assert labels(sample, 4, rotate_pick=False) == ((0, 1, 2), (2, 0, 3)), "(1 - 3) mod 4"
    assert labels(sample, 4, rotate_pick=True) == ((3, 1, 2), (1, 0, 3))


def test_translation_moves_the_maps_and_both_labels_together_within_the_map():
    height = np.zeros((6, 5), np.float32)
    height[1, 1], height[4, 3] = 1.0, 2.0
    sample = PickPlaceSample(np.zeros((6, 5, 3), np.uint8), height, (0, 1, 1), (2, 4, 3))
    rng = np.random.default_rng(0)
    for _ in range(20):
        moved = translate(sample, 3, rng)
        (_, pi, pj), (qr, qi, qj) = moved.pick, moved.place
        assert min(pi, qi) >= 0 and min(pj, qj) >= 0 and max(pi, qi) < 6 and max(pj, qj) < 5 and qr == 2
        assert moved.height[pi, pj] == 1.0 and moved.height[qi, qj] == 2.0
        assert moved.height.sum() == 3.0, "nothing wraps around"


def test_samples_are_a_pick_step_and_the_place_step_after_it(synthetic, tmp_path):
    demos = make_demos(synthetic, tmp_path / "d", 2)
    assert pick_place_steps(demos, 2) == [(0, 0), (1, 0)]
    episode = demos.episode(1)
    sample = pick_place_sample(episode, 0)
    make_env, _ = synthetic
    env = make_env()
    env.reset(seed=2)
    turn = 2 % 4
    assert sample.pick == (1, *env.block) and sample.place == ((1 + turn) % 4, *env.target)
    assert labels(sample, 4, rotate_pick=False)[1][0] == turn, "the place's turn relative to the pick"
    np.testing.assert_array_equal(sample.color, episode.color[0])


def test_only_picks_followed_by_a_place_are_learned(tmp_path):
    index = {"episodes": [{"primitives": ["push", "pick", "pick", "place", "place"]}, {"primitives": ["pick"]},
                          {"primitives": ["place", "pick", "place"]}]}
    assert pick_place_steps(DemoFolder(tmp_path, index), 3) == [(0, 2), (2, 1)]
    assert pick_place_steps(DemoFolder(tmp_path, index), 2) == [(0, 2)], "the first demonstrations only"


def test_training_lowers_the_loss_and_the_policy_then_solves_the_demonstration(synthetic, tmp_path):
    demos = make_demos(synthetic, tmp_path / "d", 1)
    config = ImitationConfig(demos=1, iterations=40, learning_rate=0.01, checkpoint_every=100)
    trainer = ImitationTrainer(demos, MODEL, config, tmp_path / "run")
    trainer.run(40)
    losses = [json.loads(line)["loss"] for line in (tmp_path / "run" / LOG_NAME).read_text().splitlines()]
    assert len(losses) == 40 and np.mean(losses[-5:]) < 0.5 * np.mean(losses[:5])
    make_env, _ = synthetic
    env = make_env()
    policy = PickPlacePolicy(MODEL, config, 4, trainer.model.state_dict())
    policy.reset(0)
    observation, info = env.reset(seed=0)
    pick = policy.act(observation, info)
    observation, _, _, _, info = env.step(pick)
    place = policy.act(observation, info)
    assert tuple(pick) == (1, 0, *env.block) and tuple(place) == (2, 0, *env.target), "the demonstration's turn"
    assert env.step(place)[2], "the one demonstration, reproduced"


def test_the_policy_picks_then_places_on_the_pre_pick_observation(synthetic, tmp_path):
    make_env, _ = synthetic
    env = make_env()
    policy = PickPlacePolicy(MODEL, ImitationConfig(), 4, {})
    policy.weights = policy.model.state_dict()
    policy.reset(0)
    observation, info = env.reset(seed=0)
    pick = policy.act(observation, info)
    assert pick[0] == 1 and pick[1] == 0, "an unrotated pick"
    seen = policy.pick[0]
    observation, _, _, _, info = env.step(np.array([1, 0, *env.block]))
    place = policy.act(observation, info)
    assert place[0] == 2 and policy.pick is None and seen["color"] is not observation["color"]


def test_a_resumed_run_matches_an_uninterrupted_one(synthetic, tmp_path):
    demos = make_demos(synthetic, tmp_path / "d", 3)
    config = ImitationConfig(demos=3, iterations=6, shift_px=2, checkpoint_every=3)
    model = ModelConfig(channels=4, dropout=0.1)  # dropout draws from torch's generator, which is checkpointed
    straight = ImitationTrainer(demos, model, config, tmp_path / "straight")
    straight.run(6)
    first = ImitationTrainer(demos, model, config, tmp_path / "resumed")
    first.run(3)
    torch.manual_seed(123)  # a fresh process would start elsewhere
    resumed = ImitationTrainer(demos, model, config, tmp_path / "resumed")
    resumed.resume()
    resumed.run(6)
    rows_a = (tmp_path / "straight" / LOG_NAME).read_text().splitlines()
    rows_b = (tmp_path / "resumed" / LOG_NAME).read_text().splitlines()
    assert rows_a == rows_b and len(rows_a) == 6
    for name, value in straight.model.state_dict().items():
        assert torch.equal(value, resumed.model.state_dict()[name]), name


def test_too_few_demonstrations_are_refused(synthetic, tmp_path):
    demos = make_demos(synthetic, tmp_path / "d", 1)
    with pytest.raises(RomannetError, match="holds 1 demonstrations, fewer than the 5"):
        ImitationTrainer(demos, MODEL, ImitationConfig(demos=5), tmp_path / "run")
