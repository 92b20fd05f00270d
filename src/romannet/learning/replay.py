"""Stochastic rank-based prioritized experience replay (SPOT / VPG), in a bounded ring buffer.

After each executed action the trainer samples one past transition to train on again:

1. candidates: stored transitions of the same primitive whose outcome (success) is the opposite of the
   current one;
2. they are sorted by surprise |prediction - label|, ascending (stable; ties by iteration);
3. the candidate at rank round(u (N - 1)) is taken, with u drawn from the density 2u on [0, 1]
   (numpy's `power(2)`), so surprising samples win: rank k (0 = least surprising) is taken with probability
   min(1, (k + 1/2) / (N - 1))^2 - max(0, (k - 1/2) / (N - 1))^2, which grows with k. Rounding gives the two
   end ranks half-width bins, so for N >= 3 the most surprising candidate itself is drawn less often than
   its neighbours (about half as often for large N; for N = 2 it wins 3 times in 4), while the more
   surprising half as a whole is drawn about 3 times in 4;
4. after training on it with its stored label, the trainer refreshes its stored prediction
   (`update_prediction`).

The anchors' off-by-one, and why it cannot happen here: VPG and SPOT searched their logs from the second
entry on (a slice log[1:t]) for candidates, then used the positions found, which count from the start of that
slice, to index the full log. Every sampled iteration was therefore the one just before a real candidate,
which may be another primitive or have the same outcome as the current action. Here the candidate positions
are computed with `np.flatnonzero` over the very storage arrays that are then indexed (their filled part
always starts at slot 0), and `sample` returns that slot, so the returned transition is always a candidate.

Storage: the per-transition fields live in arrays of length `capacity`, allocated up front; the payload
arrays (the maps given by the trainer, and the action's rotation, row and column under "action") are allocated
as (capacity, ...) on the first `add`, so the memory is bounded and known (`nbytes`). When full, each `add`
overwrites the oldest transition.
"""

from dataclasses import dataclass

import numpy as np

from romannet.sim import PRIMITIVES
from romannet.sim.actions import PixelAction

_PAYLOAD_PREFIX = "payload."
_ACTION = "action"  # the payload's (rotation, row, col) of each transition, beside its primitive's code


@dataclass(frozen=True)
class Transition:
    """One stored transition. label, prediction: the expected-reward label and the net's prediction at the
    executed pixel (reward units). payload: copies of the trainer's arrays (observation, ...)."""

    iteration: int
    action: PixelAction
    success: bool
    label: float
    prediction: float
    payload: dict[str, np.ndarray]


class RankBasedReplay:
    """A bounded replay memory of `capacity` transitions with stochastic rank-based sampling.

    Indices returned by `add` and `sample` name storage slots; a slot stays valid until `capacity` more
    transitions have been added.
    """

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self._capacity = int(capacity)
        self._size = 0
        self._cursor = 0  # the next slot to write
        self._iteration = np.zeros(capacity, dtype=np.int64)
        self._primitive = np.zeros(capacity, dtype=np.int8)  # index into PRIMITIVES
        self._success = np.zeros(capacity, dtype=np.bool_)
        self._label = np.zeros(capacity, dtype=np.float64)
        self._prediction = np.zeros(capacity, dtype=np.float64)
        self._payload: dict[str, np.ndarray] | None = None  # allocated on the first add

    @property
    def capacity(self) -> int:
        """The most transitions held at once."""
        return self._capacity

    def __len__(self) -> int:
        return self._size

    @property
    def nbytes(self) -> int:
        """Bytes held by the storage arrays (the payload's once allocated)."""
        fields = (self._iteration, self._primitive, self._success, self._label, self._prediction)
        payload = self._payload.values() if self._payload is not None else ()
        return sum(a.nbytes for a in fields) + sum(a.nbytes for a in payload)

    def add(
        self,
        iteration: int,
        action: PixelAction,
        success: bool,
        label: float,
        prediction: float,
        payload: dict[str, np.ndarray],
    ) -> int:
        """Store a transition, evicting the oldest when full; returns its slot index.

        payload: numpy arrays with the same keys, shapes and dtypes at every call (not "action").
        """
        code = _primitive_code(action.primitive)
        if not (np.isfinite(label) and np.isfinite(prediction)):
            raise ValueError(f"label and prediction must be finite, got {label}, {prediction}")
        if _ACTION in payload:
            raise ValueError(f"the payload's {_ACTION!r} is the replay's own (the action's cell)")
        arrays = {key: np.asarray(value) for key, value in payload.items()}
        arrays[_ACTION] = np.array(action.cell, dtype=np.int64)
        if self._payload is None:
            self._payload = {
                key: np.empty((self._capacity, *a.shape), dtype=a.dtype) for key, a in arrays.items()
            }
        _check_payload(self._payload, arrays)
        slot = self._cursor
        self._iteration[slot] = iteration
        self._primitive[slot] = code
        self._success[slot] = success
        self._label[slot] = label
        self._prediction[slot] = prediction
        for key, a in arrays.items():
            self._payload[key][slot] = a
        self._cursor = (slot + 1) % self._capacity
        self._size = min(self._size + 1, self._capacity)
        return slot

    def sample(
        self,
        primitive: str,
        current_success: bool,
        rng: np.random.Generator,
        exclude_iteration: int | None = None,
    ) -> int | None:
        """A slot index drawn by stochastic rank-based prioritization (steps 1-3), or None if no candidate.

        primitive, current_success: the primitive and outcome of the action just executed.
        exclude_iteration: an iteration never to return (e.g. the current one).
        """
        code = _primitive_code(primitive)
        n = self._size
        is_candidate = (self._primitive[:n] == code) & (self._success[:n] != bool(current_success))
        if exclude_iteration is not None:
            is_candidate &= self._iteration[:n] != exclude_iteration
        slots = np.flatnonzero(is_candidate)  # step 1
        if slots.size == 0:
            return None
        surprise = np.abs(self._prediction[slots] - self._label[slots])
        ranked = slots[np.lexsort((self._iteration[slots], surprise))]  # step 2: by surprise, then iteration
        u = rng.power(2.0)  # density 2u on [0, 1]
        return int(ranked[round(u * (ranked.size - 1))])  # step 3

    def get(self, index: int) -> Transition:
        """The transition in slot `index` (its payload copied)."""
        self._check_index(index)
        payload = {key: a[index].copy() for key, a in (self._payload or {}).items()}
        rotation, row, col = (int(v) for v in payload.pop(_ACTION))
        return Transition(
            iteration=int(self._iteration[index]),
            action=PixelAction(PRIMITIVES[self._primitive[index]], rotation, row, col),
            success=bool(self._success[index]),
            label=float(self._label[index]),
            prediction=float(self._prediction[index]),
            payload=payload,
        )

    def update_prediction(self, index: int, prediction: float) -> None:
        """Step 4: store the net's new prediction at slot `index` after training on it."""
        self._check_index(index)
        if not np.isfinite(prediction):
            raise ValueError(f"prediction must be finite, got {prediction}")
        self._prediction[index] = prediction

    def state_dict(self) -> dict[str, np.ndarray]:
        """The whole state as numpy arrays only (for safetensors).

        The filled slots of each field, payloads stacked under "payload.<key>", primitives as int8 codes
        into PRIMITIVES, and capacity / size / cursor as int64 arrays of shape (1,).
        """
        n = self._size
        state = {
            "capacity": np.array([self._capacity], dtype=np.int64),
            "size": np.array([n], dtype=np.int64),
            "cursor": np.array([self._cursor], dtype=np.int64),
            "iteration": self._iteration[:n].copy(),
            "primitive": self._primitive[:n].copy(),
            "success": self._success[:n].copy(),
            "label": self._label[:n].copy(),
            "prediction": self._prediction[:n].copy(),
        }
        if self._payload is not None:
            state.update({_PAYLOAD_PREFIX + key: a[:n].copy() for key, a in self._payload.items()})
        return state

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore a state written by `state_dict` into a buffer of the same capacity."""
        capacity = int(state["capacity"][0])
        if capacity != self._capacity:
            raise ValueError(f"the state has capacity {capacity}, this buffer {self._capacity}")
        n = int(state["size"][0])
        self._size = n
        self._cursor = int(state["cursor"][0])
        for name in ("iteration", "primitive", "success", "label", "prediction"):
            getattr(self, "_" + name)[:n] = state[name]
        payload = {k[len(_PAYLOAD_PREFIX) :]: a for k, a in state.items() if k.startswith(_PAYLOAD_PREFIX)}
        self._payload = None
        if payload:
            self._payload = {
                key: np.empty((capacity, *a.shape[1:]), dtype=a.dtype) for key, a in payload.items()
            }
            for key, a in payload.items():
                self._payload[key][:n] = a

    def _check_index(self, index: int) -> None:
        if not 0 <= index < self._size:
            raise IndexError(f"slot {index} is not filled (size {self._size})")


def _primitive_code(primitive: str) -> int:
    if primitive not in PRIMITIVES:
        raise ValueError(f"unknown primitive {primitive!r}; expected one of {PRIMITIVES}")
    return PRIMITIVES.index(primitive)


def _check_payload(storage: dict[str, np.ndarray], arrays: dict[str, np.ndarray]) -> None:
    if storage.keys() != arrays.keys():
        raise ValueError(f"payload keys {sorted(arrays)} differ from the first add's {sorted(storage)}")
    for key, a in arrays.items():
        if a.shape != storage[key].shape[1:] or a.dtype != storage[key].dtype:
            raise ValueError(
                f"payload {key!r}: {a.dtype}{a.shape}, expected {storage[key].dtype}{storage[key].shape[1:]}"
            )
