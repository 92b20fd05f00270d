"""Exploration: decaying epsilon-greedy, Loss Adjusted Exploration (eq. 7-8) and the policy of eq. 9.

Both schedules share one interface (`ExplorationSchedule`): read `epsilon` before acting, call
`update(loss)` after each training step, and save / restore with `state_dict` / `load_state_dict`, whose
dicts hold only plain floats, ints and lists (JSON-able), so a resumed run continues exactly.
"""

import math
from collections import deque
from collections.abc import Sequence
from typing import Any, Protocol, TypeVar

import numpy as np

T = TypeVar("T")


def decaying_epsilon(iteration: int, start: float = 0.5, decay: float = 0.99994, floor: float = 0.1) -> float:
    """The exploration probability max(start decay^iteration, floor) of VPG / RoManNet, in [0, 1].

    iteration: the training step t (>= 0).
    """
    if iteration < 0:
        raise ValueError(f"iteration must be >= 0, got {iteration}")
    return max(start * decay**iteration, floor)


def lae_boltzmann(loss: float, sigma: float, alpha: float = 1.0) -> float:
    """f(L, sigma) = (1 - e^(-|alpha L| / sigma)) / (1 + e^(-|alpha L| / sigma)) (eq. 7), in [0, 1).

    This equals tanh(|alpha L| / (2 sigma)). loss: L, the (robust) training loss, unitless.
    sigma: the inverse sensitivity (> 0). alpha: a scale on the loss.
    """
    if sigma <= 0.0:
        raise ValueError(f"sigma must be > 0, got {sigma}")
    decay = math.exp(-abs(alpha * loss) / sigma)
    return (1.0 - decay) / (1.0 + decay)  # eq. 7


class ExplorationSchedule(Protocol):
    """What the trainer needs of an exploration schedule."""

    @property
    def epsilon(self) -> float: ...

    def update(self, loss: float) -> float: ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...


class LossAdjustedExploration:
    """Loss Adjusted Exploration (eq. 8): E <- beta f(L, sigma) + (1 - beta) E after each training step.

    L is the mean of the last `window` losses (RoManNet: 10). Defaults from RoManNet's public code:
    initial epsilon 0.5, beta 0.25, sigma 0.33, alpha 1.
    """

    def __init__(
        self,
        epsilon: float = 0.5,
        beta: float = 0.25,
        sigma: float = 0.33,
        alpha: float = 1.0,
        window: int = 10,
    ) -> None:
        if not 0.0 <= epsilon <= 1.0:
            raise ValueError(f"epsilon must be in [0, 1], got {epsilon}")
        if not 0.0 <= beta < 1.0:
            raise ValueError(f"beta must be in [0, 1), got {beta}")
        if sigma <= 0.0:
            raise ValueError(f"sigma must be > 0, got {sigma}")
        if window < 1:
            raise ValueError(f"window must be >= 1, got {window}")
        self._epsilon = float(epsilon)
        self.beta = float(beta)
        self.sigma = float(sigma)
        self.alpha = float(alpha)
        self._losses: deque[float] = deque(maxlen=window)

    @property
    def epsilon(self) -> float:
        """The current exploration probability E, in [0, 1]."""
        return self._epsilon

    def update(self, loss: float) -> float:
        """Record a training loss (finite), apply eq. 8 with L = the window's mean, and return the new E."""
        if not math.isfinite(loss):
            raise ValueError(f"the loss must be finite, got {loss}")
        self._losses.append(float(loss))
        mean_loss = sum(self._losses) / len(self._losses)
        boltzmann = lae_boltzmann(mean_loss, self.sigma, self.alpha)
        self._epsilon = self.beta * boltzmann + (1.0 - self.beta) * self._epsilon  # eq. 8
        return self._epsilon

    def state_dict(self) -> dict[str, Any]:
        """The whole state as plain floats, an int and a list of floats."""
        return {
            "epsilon": self._epsilon,
            "beta": self.beta,
            "sigma": self.sigma,
            "alpha": self.alpha,
            "window": self._losses.maxlen,
            "losses": list(self._losses),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a state written by `state_dict`."""
        self._epsilon = float(state["epsilon"])
        self.beta = float(state["beta"])
        self.sigma = float(state["sigma"])
        self.alpha = float(state["alpha"])
        self._losses = deque((float(v) for v in state["losses"]), maxlen=int(state["window"]))


class DecayingEpsilonGreedy:
    """Decaying epsilon-greedy (VPG / RoManNet): epsilon = max(start decay^t, floor) at training step t.

    `update(loss)` ignores the loss and advances t, so the trainer can swap it for `LossAdjustedExploration`.
    """

    def __init__(self, start: float = 0.5, decay: float = 0.99994, floor: float = 0.1) -> None:
        if not (0.0 <= start <= 1.0 and 0.0 <= floor <= 1.0 and 0.0 < decay <= 1.0):
            raise ValueError(f"need start, floor in [0, 1], decay in (0, 1]; got {start}, {floor}, {decay}")
        self.start = float(start)
        self.decay = float(decay)
        self.floor = float(floor)
        self.iteration = 0

    @property
    def epsilon(self) -> float:
        """The current exploration probability, in [0, 1]."""
        return decaying_epsilon(self.iteration, self.start, self.decay, self.floor)

    def update(self, loss: float) -> float:
        """Advance one training step (the loss is unused) and return the new epsilon."""
        self.iteration += 1
        return self.epsilon

    def state_dict(self) -> dict[str, Any]:
        """The whole state as plain floats and an int."""
        return {"start": self.start, "decay": self.decay, "floor": self.floor, "iteration": self.iteration}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a state written by `state_dict`."""
        self.start = float(state["start"])
        self.decay = float(state["decay"])
        self.floor = float(state["floor"])
        self.iteration = int(state["iteration"])


def choose_action(
    candidates: Sequence[T], greedy: T, epsilon: float, rng: np.random.Generator
) -> tuple[T, bool]:
    """The epsilon-greedy / LAE policy (eq. 9): returns (action, explored).

    Draws xi ~ U[0, 1); if xi < epsilon, returns a candidate drawn uniformly from `candidates` (the top-k
    action candidates) and explored = True, else `greedy` (the arg max of Q) and explored = False.
    epsilon: the exploration probability, in [0, 1]. rng: the source of randomness (seed it to repeat).
    """
    if not 0.0 <= epsilon <= 1.0:
        raise ValueError(f"epsilon must be in [0, 1], got {epsilon}")
    if len(candidates) == 0:
        raise ValueError("no action candidates")
    if rng.random() < epsilon:  # eq. 9
        return candidates[int(rng.integers(len(candidates)))], True
    return greedy, False
