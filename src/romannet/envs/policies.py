"""Scripted policies on the environments: uniform random over the allowed pixel actions, and each task's oracle."""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from romannet.envs.manipulation import ManipulationEnv
from romannet.errors import RomannetError
from romannet.sim.actions import PixelAction


class Policy(Protocol):
    """What the evaluation harness drives: one action per observation."""

    #: Whether the last action explored (False for greedy and scripted policies).
    explored: bool

    def reset(self, seed: int) -> None:
        """A new trial begins."""

    def act(self, observation: dict[str, Any], info: dict[str, Any]) -> PixelAction:
        """The pixel action to take; ``info`` is the environment's last (its ``allowed_primitives`` say which
        primitives the state allows)."""
        ...


class RandomPolicy:
    """Uniform over the pixel actions of the primitives the state allows."""

    explored = False

    def __init__(self, env: ManipulationEnv) -> None:
        self.env = env
        self.rng = np.random.default_rng(0)

    def reset(self, seed: int) -> None:
        self.rng = np.random.default_rng([seed, 7])

    def act(self, observation: dict[str, Any], info: dict[str, Any]) -> PixelAction:
        allowed = info["allowed_primitives"]
        primitive = allowed[int(self.rng.integers(len(allowed)))]
        _, rotations, rows, cols = self.env.action_grid.sizes
        return PixelAction(primitive, self.rng.integers(rotations), self.rng.integers(rows), self.rng.integers(cols))


class OraclePolicy:
    """The task's scripted expert, which reads the simulator's true state and looks ahead."""

    explored = False

    def __init__(self, env: ManipulationEnv) -> None:
        self.env = env

    def reset(self, seed: int) -> None:
        """The oracle keeps no state between trials."""

    def act(self, observation: dict[str, Any], info: dict[str, Any]) -> PixelAction:
        grid = self.env.action_grid
        return grid.nearest(self.env.task.oracle(self.env.bench, grid.snap))


SCRIPTED = {"random": RandomPolicy, "oracle": OraclePolicy}


def make_scripted_policy(name: str, env: ManipulationEnv) -> Policy:
    """``random`` or ``oracle``."""
    if name not in SCRIPTED:
        raise RomannetError(f"unknown policy '{name}' (expected one of {', '.join(SCRIPTED)})")
    return SCRIPTED[name](env)
