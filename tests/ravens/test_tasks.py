"""Each task's scene and oracle (the full figures over many episodes: benchmarks/ravens_env_oracles.py)."""

import numpy as np
import pytest

from romannet.errors import RomannetError
from romannet.ravens.env import RavensEnv
from romannet.ravens.policies import OraclePolicy
from romannet.ravens.tasks import available, make_ravens_task
from romannet.ravens.tasks.assembling_kits import TEST_SHAPES, TRAIN_SHAPES
from romannet.ravens.tasks.towers_of_hanoi import solve

FAST = ["align-box-corner", "block-insertion", "place-red-in-green", "stack-block-pyramid", "packing-boxes",
        "assembling-kits"]


def _oracle_episode(env: RavensEnv, seed: int, steps: int | None = None) -> dict:
    observation, info = env.reset(seed=seed)
    policy = OraclePolicy(env)
    terminated = truncated = False
    while not (terminated or truncated) and (steps is None or info.get("steps", 0) < steps):
        observation, _, terminated, truncated, info = env.step(policy.act(observation, info))
    return info


def test_all_ten_tasks_are_there_and_an_unknown_one_is_refused():
    assert len(available()) == 10
    with pytest.raises(RomannetError, match="unknown Ravens task"):
        make_ravens_task("stack-blocks")


@pytest.mark.parametrize("task", FAST)
def test_the_oracle_completes_the_fast_tasks(small_ravens, task):
    env = RavensEnv(task, small_ravens)
    info = _oracle_episode(env, seed=1)
    env.close()
    assert info["total_reward"] > 0.99 and info["success"]


def test_the_oracle_solves_the_towers_in_the_seven_optimal_moves(small_ravens):
    assert solve(3, 0, 1, 2) == [(0, 2), (1, 1), (0, 1), (2, 2), (0, 0), (1, 2), (0, 2)]
    env = RavensEnv("towers-of-hanoi", small_ravens)
    info = _oracle_episode(env, seed=3)
    env.close()
    assert info["total_reward"] > 0.99 and info["steps"] == 7


def test_the_oracle_sweeps_the_pile_into_the_square(small_ravens):
    env = RavensEnv("sweeping-piles", small_ravens)
    info = _oracle_episode(env, seed=3)
    env.close()
    assert info["total_reward"] > 0.99


def test_palletizing_credits_each_box_put_on_the_pallet(small_ravens):
    env = RavensEnv("palletizing-boxes", small_ravens)
    info = _oracle_episode(env, seed=1, steps=4)
    env.close()
    assert info["total_reward"] == pytest.approx(4 / 18, abs=0.01)


def test_assembling_kits_keeps_six_shapes_for_test_episodes(small_ravens):
    assert len(TRAIN_SHAPES) == 14 and len(TEST_SHAPES) == 6 and not set(TRAIN_SHAPES) & set(TEST_SHAPES)
    env = RavensEnv("assembling-kits", small_ravens)
    for mode, pool in (("train", TRAIN_SHAPES), ("test", TEST_SHAPES)):
        env.reset(seed=4, options={"mode": mode})
        assert {obj.name for obj in env.bench.scene.objects} <= set(pool)
    env.close()


def test_the_rope_is_a_chain_of_twenty_beads_a_bead_apart(small_ravens):
    env = RavensEnv("manipulating-rope", small_ravens)
    env.reset(seed=1)
    beads = np.array([env.bench.pose(bead)[0] for bead in env.task.beads])
    env.close()
    assert len(beads) == 20
    assert np.linalg.norm(np.diff(beads[:, :2], axis=0), axis=1) == pytest.approx(np.full(19, 0.014), abs=0.002)


@pytest.mark.parametrize("task", ["packing-boxes", "place-red-in-green"])
def test_the_seed_fixes_the_scene(small_ravens, task):
    env = RavensEnv(task, small_ravens)
    scenes = []
    for _ in range(2):
        env.reset(seed=11)
        scenes.append(np.array([env.bench.pose(obj)[0] for obj in env.bench.scene.objects]))
    env.reset(seed=13)
    other = np.array([env.bench.pose(obj)[0] for obj in env.bench.scene.objects])
    env.close()
    assert np.array_equal(scenes[0], scenes[1])
    assert scenes[0].shape != other.shape or not np.allclose(scenes[0], other)
