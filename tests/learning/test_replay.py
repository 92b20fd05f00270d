import numpy as np
import pytest
from safetensors.numpy import load as load_safetensors
from safetensors.numpy import save as save_safetensors

from romannet.errors import RomannetError
from romannet.learning.replay import PRIMITIVES, RankBasedReplay
from romannet.sim.actions import PixelAction


def _payload(i: int) -> dict[str, np.ndarray]:
    return {"observation": np.full((4, 6, 6), i, dtype=np.float32)}


def _action(primitive: str, i: int) -> PixelAction:
    return PixelAction(primitive, i % 18, i, 2 * i)


def _random_buffer(capacity: int, count: int, seed: int) -> RankBasedReplay:
    rng = np.random.default_rng(seed)
    replay = RankBasedReplay(capacity)
    for i in range(count):
        replay.add(
            iteration=i,
            action=_action(PRIMITIVES[int(rng.integers(3))], i),
            success=bool(rng.integers(2)),
            label=float(rng.uniform(0.0, 1.5)),
            prediction=float(rng.uniform(0.0, 1.5)),
            payload=_payload(i),
        )
    return replay


def _rank_probabilities(n: int) -> np.ndarray:
    """P(round(u (n - 1)) = k) for u of density 2u on [0, 1]."""
    k = np.arange(n)
    upper = np.clip((k + 0.5) / (n - 1), 0.0, 1.0)
    lower = np.clip((k - 0.5) / (n - 1), 0.0, 1.0)
    return upper**2 - lower**2


def _ranked_buffer(surprises: list[float]) -> RankBasedReplay:
    """Pick failures with the given surprises (label 0, prediction = surprise), in shuffled slot order."""
    replay = RankBasedReplay(len(surprises) + 1)
    order = np.random.default_rng(0).permutation(len(surprises))
    for iteration in order:
        i = int(iteration)
        replay.add(i, _action("pick", i), False, 0.0, surprises[i], _payload(i))
    return replay


def _draw_iterations(replay: RankBasedReplay, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    slots = [replay.sample("pick", True, rng) for _ in range(n)]
    return np.array([replay.get(s).iteration for s in slots if s is not None])


def test_sample_returns_none_without_candidates():
    rng = np.random.default_rng(0)
    replay = RankBasedReplay(10)
    assert replay.sample("push", True, rng) is None
    replay.add(0, _action("push", 0), True, 0.5, 0.1, _payload(0))
    replay.add(1, _action("pick", 1), False, 0.0, 0.3, _payload(1))
    assert replay.sample("push", True, rng) is None  # the only push has the same outcome
    assert replay.sample("place", False, rng) is None  # no place at all
    assert replay.sample("pick", False, rng) is None  # the only pick has the same outcome
    assert replay.sample("pick", True, rng, exclude_iteration=1) is None


@pytest.mark.parametrize(("capacity", "count"), [(300, 200), (50, 173)])
def test_only_same_primitive_opposite_outcome_transitions_are_returned(capacity, count):
    replay = _random_buffer(capacity, count, seed=4)
    rng = np.random.default_rng(5)
    for _ in range(600):
        primitive = PRIMITIVES[int(rng.integers(3))]
        current_success = bool(rng.integers(2))
        excluded = int(rng.integers(count))
        slot = replay.sample(primitive, current_success, rng, exclude_iteration=excluded)
        assert slot is not None
        t = replay.get(slot)
        assert t.action.primitive == primitive
        assert t.success is not current_success
        assert t.iteration != excluded


def test_no_off_by_one_when_every_candidate_follows_a_non_candidate():
    # alternate successful pushes and failed picks: the anchors' bug would return the push before each pick
    replay = RankBasedReplay(40)
    for i in range(40):
        if i % 2 == 0:
            replay.add(i, _action("push", i), True, 0.5, 0.0, _payload(i))
        else:
            replay.add(i, _action("pick", i), False, 0.0, 0.01 * i, _payload(i))
    rng = np.random.default_rng(6)
    for _ in range(500):
        t = replay.get(replay.sample("pick", True, rng))  # type: ignore[arg-type]
        assert (t.action, t.success, t.iteration % 2) == (_action("pick", t.iteration), False, 1)
        np.testing.assert_array_equal(t.payload["observation"], np.full((4, 6, 6), t.iteration, np.float32))


def test_rank_frequencies_match_the_density_2u():
    surprises = [0.9, 0.1, 0.5, 0.3, 0.7]  # iteration i has surprise surprises[i]
    replay = _ranked_buffer(surprises)
    n = 40_000
    iterations = _draw_iterations(replay, n, seed=7)
    rank_of_iteration = np.argsort(np.argsort(surprises))
    frequencies = np.bincount(rank_of_iteration[iterations], minlength=5) / n
    probabilities = _rank_probabilities(5)
    np.testing.assert_allclose(frequencies, probabilities, atol=5 * np.sqrt(0.25 / n))
    # surprising samples win: frequencies grow with surprise up to the half-width last bin,
    # the more surprising half is drawn about 3 times in 4, the least surprising one almost never
    assert np.all(np.diff(frequencies[:-1]) > 0)
    assert frequencies[2:].sum() > 0.7
    assert frequencies[0] == frequencies.min()


def test_the_most_surprising_of_two_candidates_is_chosen_most_often():
    replay = _ranked_buffer([0.2, 0.6])
    iterations = _draw_iterations(replay, 10_000, seed=8)
    assert np.mean(iterations == 1) == pytest.approx(0.75, abs=0.02)


def test_ties_are_ranked_by_iteration():
    replay = _ranked_buffer([0.4, 0.4])
    iterations = _draw_iterations(replay, 10_000, seed=9)
    assert np.mean(iterations == 1) == pytest.approx(0.75, abs=0.02)  # the later one ranks higher


def test_update_prediction_changes_the_ranking():
    replay = _ranked_buffer([0.2, 0.6])  # iteration 1 is the more surprising
    slot_of = {replay.get(s).iteration: s for s in range(len(replay))}
    replay.update_prediction(slot_of[1], 0.0)  # iteration 1 now has surprise 0
    assert replay.get(slot_of[1]).prediction == 0.0
    iterations = _draw_iterations(replay, 10_000, seed=10)
    assert np.mean(iterations == 0) == pytest.approx(0.75, abs=0.02)


def test_oldest_transition_is_evicted_at_capacity():
    replay = RankBasedReplay(3)
    slots = [replay.add(i, _action("push", i), True, 0.5, 0.0, _payload(i)) for i in range(5)]
    assert slots == [0, 1, 2, 0, 1]
    assert len(replay) == 3
    assert sorted(replay.get(s).iteration for s in range(3)) == [2, 3, 4]
    assert replay.get(0).iteration == 3
    with pytest.raises(IndexError):
        RankBasedReplay(3).get(0)


def test_memory_is_allocated_once_and_bounded():
    replay = RankBasedReplay(8)
    empty = replay.nbytes
    replay.add(0, _action("push", 0), True, 0.5, 0.0, _payload(0))
    payload_bytes = 8 * (4 * 6 * 6 * 4 + 3 * 8)  # the maps, and the action's rotation, row and column
    assert replay.nbytes == empty + payload_bytes
    for i in range(1, 30):
        replay.add(i, _action("place", i), False, 0.0, 0.0, _payload(i))
    assert replay.nbytes == empty + payload_bytes


def test_payloads_must_keep_their_keys_shapes_and_dtypes():
    replay = RankBasedReplay(4)
    replay.add(0, _action("push", 0), True, 0.5, 0.0, _payload(0))
    bad_payloads = [
        {**_payload(1), "extra": np.zeros(2, np.float32)},
        {**_payload(1), "action": np.zeros(3, np.int64)},  # the replay's own
        {**_payload(1), "observation": np.zeros((4, 6, 7), np.float32)},
        {**_payload(1), "observation": np.zeros((4, 6, 6), np.float64)},
    ]
    for payload in bad_payloads:
        with pytest.raises(ValueError):
            replay.add(1, _action("push", 1), True, 0.5, 0.0, payload)
    with pytest.raises(RomannetError, match="unknown primitive"):
        replay.add(1, _action("throw", 1), True, 0.5, 0.0, _payload(1))
    with pytest.raises(ValueError):
        replay.add(1, _action("push", 1), True, float("nan"), 0.0, _payload(1))
    assert len(replay) == 1


def test_get_returns_copies():
    replay = RankBasedReplay(2)
    replay.add(0, _action("pick", 0), True, 1.0, 0.4, _payload(0))
    t = replay.get(0)
    assert (t.iteration, t.action, t.success, t.label, t.prediction) == (0, _action("pick", 0), True, 1.0, 0.4)
    t.payload["observation"][:] = 7.0
    assert not replay.get(0).payload["observation"].any()


@pytest.mark.parametrize(("capacity", "count"), [(64, 0), (64, 40), (32, 90)])
def test_state_dict_round_trips_through_safetensors(capacity, count):
    replay = _random_buffer(capacity, count, seed=11)
    state = replay.state_dict()
    assert all(isinstance(v, np.ndarray) for v in state.values())
    restored = RankBasedReplay(capacity)
    restored.load_state_dict(load_safetensors(save_safetensors(state)))
    assert len(restored) == len(replay)
    assert restored.nbytes == replay.nbytes
    rng_a, rng_b = np.random.default_rng(12), np.random.default_rng(12)
    for k in range(200):
        primitive, success = PRIMITIVES[k % 3], k % 2 == 0
        assert restored.sample(primitive, success, rng_a) == replay.sample(primitive, success, rng_b)
    for s in range(len(replay)):
        a, b = replay.get(s), restored.get(s)
        assert (a.iteration, a.action, a.success, a.label, a.prediction) == (
            b.iteration,
            b.action,
            b.success,
            b.label,
            b.prediction,
        )
        for key in a.payload:
            np.testing.assert_array_equal(a.payload[key], b.payload[key])
    # the write position survives too: the next add evicts the same slot in both
    assert restored.add(999, _action("push", 999), True, 0.5, 0.0, _payload(999)) == replay.add(
        999, _action("push", 999), True, 0.5, 0.0, _payload(999)
    )


def test_load_state_dict_rejects_another_capacity():
    state = _random_buffer(16, 5, seed=13).state_dict()
    with pytest.raises(ValueError):
        RankBasedReplay(17).load_state_dict(state)
