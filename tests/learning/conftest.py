"""Synthetic environments (no simulator): tiny rectangular maps, actions as the tasks' environments take them, each
with a scripted oracle. A pick-and-place one (a red block and a green target at cells drawn from the seed; the
oracle fails on some seeds) and a push one (two blocks to push in turn)."""

from __future__ import annotations

import os
import signal
from types import SimpleNamespace
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from romannet.distributed import ray_session
from romannet.learning.checkpoint import load_checkpoint
from romannet.sim.actions import PixelAction

H, W, R = 12, 10, 4


def synthetic_spaces() -> tuple[spaces.Dict, spaces.MultiDiscrete]:
    """The synthetic environments' observations (colour, height, holding) and actions (primitive, rotation, row,
    col), as the tasks' environments have them."""
    boxes = {"color": spaces.Box(0, 255, (H, W, 3), np.uint8), "height": spaces.Box(0, 1, (H, W), np.float32),
             "holding": spaces.Discrete(2)}
    return spaces.Dict(boxes), spaces.MultiDiscrete([3, R, H, W])


class SyntheticEnv(gym.Env):
    """Actions (primitive, rotation, row, col), a pick then a place, "holding" observed; two steps at most. Placing
    the block on the target at rotation ``seed % R`` (relative to the pick's) scores 1; the total is reported under
    ``reward_key``."""

    task = SimpleNamespace(primitives=("pick", "place"))  # what a policy reads of the environment's task

    def __init__(self, reward_key: str = "total_reward") -> None:
        self.reward_key = reward_key
        self.observation_space, self.action_space = synthetic_spaces()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        rng = np.random.default_rng(seed)
        self.seed_, self.mode = seed, (options or {}).get("mode")
        self.block = tuple(int(v) for v in rng.integers((H, W)))
        self.target = tuple(int(v) for v in rng.integers((H, W)))
        self.turn = int(seed) % R
        self.held: int | None = None
        self.total, self.steps = 0.0, 0
        return self._observation(), {self.reward_key: 0.0}

    def step(self, action):
        a = [int(v) for v in np.asarray(action).reshape(-1)]
        self.steps += 1
        if a[0] == 1:
            self.held = a[1] if (a[2], a[3]) == self.block else None
            placed = None
        else:
            placed = self.held is not None and (a[2], a[3]) == self.target and (a[1] - self.held) % R == self.turn
        if placed:
            self.total = 1.0
        done = self.total > 0.99
        truncated = not done and self.steps >= 2
        return self._observation(), 0.0, done, truncated, {self.reward_key: self.total}

    def _observation(self) -> dict[str, Any]:
        color = np.zeros((H, W, 3), np.uint8)
        height = np.zeros((H, W), np.float32)
        color[self.target] = (0, 200, 0)
        if self.held is None and self.total < 1:
            color[self.block], height[self.block] = (200, 0, 0), 0.04
        return {"color": color, "height": height, "holding": int(self.held is not None)}


class SyntheticOracle:
    """Solves every seed except those with ``seed % 6 == 4``, where it places one cell off the target."""

    explored = False

    def __init__(self, env: SyntheticEnv) -> None:
        self.env = env

    def reset(self, seed: int) -> None:
        self.fails = seed % 6 == 4

    def act(self, observation: dict[str, Any], info: dict[str, Any]) -> PixelAction:
        env = self.env
        target = (env.target[0], (env.target[1] + 1) % W) if self.fails else env.target
        pick_rotation = 1
        if not observation["holding"]:
            return PixelAction("pick", pick_rotation, *env.block)
        return PixelAction("place", (pick_rotation + env.turn) % R, *target)


class SyntheticPushEnv(gym.Env):
    """Actions (primitive, rotation, row, col), pushes only, "holding" always 0; three steps at most. A red and a
    blue block at cells drawn from the seed; a push at rotation ``seed % R`` from a block's cell sweeps it away
    (any other action does nothing), and each one swept adds 0.5 to ``total_reward``."""

    task = SimpleNamespace(primitives=("push",))
    colors = ((200, 0, 0), (0, 0, 200))

    def __init__(self) -> None:
        self.observation_space, self.action_space = synthetic_spaces()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        rng = np.random.default_rng(seed)
        cells = rng.choice(H * W, 2, replace=False)
        self.blocks: list[tuple[int, int] | None] = [divmod(int(cell), W) for cell in cells]
        self.turn = int(seed) % R
        self.steps = 0
        return self._observation(), self._info()

    def step(self, action):
        a = [int(v) for v in np.asarray(action).reshape(-1)]
        self.steps += 1
        if a[0] == 0 and a[1] == self.turn and (a[2], a[3]) in self.blocks:
            self.blocks[self.blocks.index((a[2], a[3]))] = None
        done = self.blocks == [None, None]
        return self._observation(), 0.0, done, not done and self.steps >= 3, self._info()

    def _info(self) -> dict[str, Any]:
        return {"total_reward": 0.5 * self.blocks.count(None)}

    def _observation(self) -> dict[str, Any]:
        color = np.zeros((H, W, 3), np.uint8)
        height = np.zeros((H, W), np.float32)
        for block, rgb in zip(self.blocks, self.colors, strict=True):
            if block is not None:
                color[block], height[block] = rgb, 0.04
        return {"color": color, "height": height, "holding": 0}


class SyntheticPushOracle:
    """Pushes the red block, then the blue one, each at the seed's rotation from its cell."""

    explored = False

    def __init__(self, env: SyntheticPushEnv) -> None:
        self.env = env

    def reset(self, seed: int) -> None:
        pass

    def act(self, observation: dict[str, Any], info: dict[str, Any]) -> PixelAction:
        block = next(block for block in self.env.blocks if block is not None)
        return PixelAction("push", self.env.turn, *block)


@pytest.fixture
def synthetic():
    """(make_env(reward_key), SyntheticOracle)."""
    return SyntheticEnv, SyntheticOracle


@pytest.fixture
def synthetic_push():
    """(make_env(), SyntheticPushOracle)."""
    return SyntheticPushEnv, SyntheticPushOracle


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray of 2 CPUs for the module's runs (each run uses it and leaves it running)."""
    pytest.importorskip("ray")
    with ray_session(2) as ray:
        yield ray


@pytest.fixture
def check_ctrl_c():
    """check(trainer, run_dir): Ctrl-C during ``trainer.run`` saves a checkpoint and stops after that iteration, and
    the caller's SIGINT handler is back afterwards."""

    def check(trainer, run_dir) -> None:
        before = signal.getsignal(signal.SIGINT)

        def interrupt(row):
            if row["iteration"] == 1:
                os.kill(os.getpid(), signal.SIGINT)

        trainer.run(10, interrupt)
        assert trainer.interrupted and trainer.iteration == 2
        assert load_checkpoint(run_dir).iteration == 2
        assert signal.getsignal(signal.SIGINT) == before, "the caller's handler is back"

    return check
