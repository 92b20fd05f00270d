"""A trained PAC-RoManNet as a policy: greedy, deterministic, its weights restored for every trial (the paper's
evaluation), the previous action's Q map fed back as during training."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from romannet.envs.manipulation import ManipulationEnv
from romannet.errors import RomannetError
from romannet.learning.checkpoint import load_checkpoint
from romannet.learning.config import LearningConfig, ModelConfig
from romannet.learning.trainer import build_model, decide
from romannet.models import greedy_action
from romannet.sim import PRIMITIVES
from romannet.typed_config import build


class GreedyPolicy:
    """arg max over the allowed networks' Q maps; ``last_q`` keeps the maps of the last decision."""

    explored = False

    def __init__(self, env: ManipulationEnv, model: ModelConfig, weights: dict[str, torch.Tensor],
                 decision_norm: str = "batch") -> None:
        self.env = env
        self.decision_norm = decision_norm
        self.model = build_model(model, env)
        self.weights = weights
        self.prev_q: np.ndarray | None = None
        self.last_q: dict[str, torch.Tensor] = {}

    @classmethod
    def from_run(cls, run_dir: Path, env: ManipulationEnv) -> GreedyPolicy:
        """The latest checkpoint of a training run's folder (its config.json says the model)."""
        config_path = run_dir / "config.json"
        if not config_path.exists():
            raise RomannetError(f"{run_dir} is not a training run (no config.json)")
        try:
            saved = json.loads(config_path.read_text())
        except json.JSONDecodeError as exc:
            raise RomannetError(f"{config_path} is not valid JSON: {exc}") from None
        model = build(ModelConfig, saved.get("model", {}), "model")
        learning = build(LearningConfig, saved.get("learning", {}), "learning")
        policy = cls(env, model, {}, learning.decision_norm)
        policy.weights = load_checkpoint(run_dir, expected_model=policy.model.state_dict()).model
        return policy

    def reset(self, seed: int) -> None:
        """Restore the trained weights and forget the previous action."""
        self.model.load_state_dict(self.weights)
        self.prev_q = None

    def act(self, observation: dict[str, Any], info: dict[str, Any]) -> np.ndarray:
        self.last_q = decide(self.model, observation, self.prev_q, self.env.allowed_primitives(), self.decision_norm)
        primitive, rotation, row, col, _ = greedy_action(self.last_q)
        self.prev_q = self.last_q[primitive][rotation].numpy().astype(np.float32)
        return np.array([PRIMITIVES.index(primitive), rotation, row, col], dtype=np.int64)
