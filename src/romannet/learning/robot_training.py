"""Learning on a robot (``romannet robot train``): the Trainer of ``romannet train`` on a robot's bench, with what a
robot changes.

- A protective stop or a lost connection fails the action (the bench's outcome) and stops the run as Ctrl-C does:
  the iteration is logged and a checkpoint saved, and ``--resume`` continues after it.
- A resumed run cannot replay the current trial's actions as the simulation does (they would move the robot again):
  the trial goes on from the scene as the stop left it, the environment's counters starting again (its cutoff
  and step cap count from there), the learner's state exactly as it was.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from romannet.envs.manipulation import ManipulationEnv
from romannet.learning.agent import Rollout
from romannet.learning.config import LearningConfig, ModelConfig
from romannet.learning.trainer import Trainer


class RobotRollout(Rollout):
    """A rollout whose trial, on a resume, goes on from the scene as it is."""

    def rebuild(self, trial: int, actions: list[list[int]]) -> None:
        self.start_trial(trial)
        self.trial_actions = [list(action) for action in actions]


class RobotTrainer(Trainer):
    """The Trainer on a robot's bench (``env.bench``, a :class:`~romannet.robot.bench.RobotBench`)."""

    def __init__(self, env: ManipulationEnv, model: ModelConfig, learning: LearningConfig, run_dir: Path,
                 device: str | torch.device = "auto") -> None:
        super().__init__(env, model, learning, run_dir, device)
        self.rollout = RobotRollout(env, self.agent, self.trial_seed)
        #: Why the arm stopped the run, if it did.
        self.stopped: str | None = None

    def step(self) -> dict[str, Any]:
        row = super().step()
        stopped = self.env.bench.stopped
        if stopped is not None:
            self.stopped = stopped
            self._stop_requested = True  # the run ends as on Ctrl-C: this iteration logged, then a checkpoint
        return row
