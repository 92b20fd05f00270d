"""A trained PAC-RoManNet as a policy: greedy, deterministic, its weights restored for every trial (the paper's
evaluation), the previous action's Q map fed back as during training.

``GreedyPolicy`` runs a ``romannet train`` run (trial and error), learning within a trial with the training run's
learning step (learning/step.py); ``DemonstrationPolicy`` a ``romannet train-demos`` run (the pick-place kind:
greedy pick, then the place conditioned on the pick's map, both on the pre-pick observation; the push kind: greedy
push).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any, TypeVar

import gymnasium as gym
import numpy as np
import torch

from romannet.envs.manipulation import ManipulationEnv
from romannet.errors import RomannetError
from romannet.learning.checkpoint import load_checkpoint, model_difference
from romannet.learning.config import ImitationConfig, LearningConfig, ModelConfig
from romannet.learning.demos import action_rotations
from romannet.learning.imitation import (
    PICK,
    PLACE,
    PUSH,
    Kind,
    build_model,
    greedy_cell,
    learned_kind,
    pick_maps,
    pick_q_input,
    place_maps,
    push_maps,
    task_kind,
)
from romannet.learning.step import LearningStep, action_reward
from romannet.learning.trainer import Pending, decide, decision_mode
from romannet.learning.trainer import build_model as build_trial_and_error_model
from romannet.models import greedy_action
from romannet.sim import PRIMITIVES
from romannet.typed_config import build

T = TypeVar("T")


class GreedyPolicy:
    """arg max over the allowed networks' Q maps; ``last_q`` keeps the maps of the last decision.

    With ``learning.learn_while_evaluating`` (the default) the policy also learns within a trial as the paper's
    evaluation does: before each decision it trains once on the previous action's outcome, the label of eq. 2
    bootstrapped with this state's greedy Q and spread as in training (the training run's method and settings;
    no exploration, no replay): ``learning_step`` is the Trainer's learning step (learning/step.py) alone.
    ``reset`` restores the trained weights, a fresh optimiser and the torch random state from the trial's seed,
    so a trial's actions depend on its seed only, in any order or process.
    """

    explored = False

    def __init__(self, env: ManipulationEnv, model: ModelConfig, weights: dict[str, torch.Tensor],
                 learning: LearningConfig | None = None) -> None:
        self.env = env
        self.learning = learning or LearningConfig()
        # Unseeded: ``reset`` replaces the initial weights with ``weights`` before any use.
        self.model = build_trial_and_error_model(model, env)
        self.learning_step = LearningStep(self.model, self.learning, env)
        self.weights = weights
        self.prev_q: np.ndarray | None = None
        self.last_q: dict[str, torch.Tensor] = {}
        self.pending: Pending | None = None
        self.progress = 0.0  # P of the state the pending action was chosen in

    @classmethod
    def from_run(cls, run_dir: Path, env: ManipulationEnv, learning: LearningConfig | None = None) -> GreedyPolicy:
        """The latest checkpoint of a training run's folder (its config.json says the model, and the learning
        settings unless ``learning`` is given)."""
        model, saved = _saved_sections(run_dir, "learning", LearningConfig)
        policy = cls(env, model, {}, learning or saved)
        policy.weights = load_checkpoint(run_dir, expected_model=policy.model.state_dict()).model
        return policy

    def reset(self, seed: int) -> None:
        """Restore the trained weights and a fresh optimiser, seed the learning step's dropout by the trial,
        and forget the previous action."""
        self.model.load_state_dict(self.weights)
        self.learning_step.reset_optimizer()
        torch.manual_seed(seed)
        self.prev_q = None
        self.pending = None
        self.progress = 0.0

    def act(self, observation: dict[str, Any], info: dict[str, Any]) -> np.ndarray:
        self.last_q = decide(self.model, observation, self.prev_q, self.env.allowed_primitives(),
                             self.learning.decision_norm)
        primitive, rotation, row, col, q_value = greedy_action(self.last_q)
        if self.pending is not None and self.learning.learn_while_evaluating:
            self._learn_previous(info, next_max_q=q_value)
        self.progress = float(info["progress"])
        prev_q_input = self.prev_q if self.prev_q is not None else np.zeros_like(observation["height"])
        self.pending = Pending(0, observation["color"], observation["height"], prev_q_input, primitive, rotation,
                               row, col, 0.0, False, float(q_value))
        self.prev_q = self.last_q[primitive][rotation].numpy().astype(np.float32)
        return np.array([PRIMITIVES.index(primitive), rotation, row, col], dtype=np.int64)

    def _learn_previous(self, info: dict[str, Any], next_max_q: float) -> None:
        """One learning step on the previous action, whose outcome (X, P) ``info`` reports."""
        p, self.pending = self.pending, None
        reward = action_reward(self.learning, p.primitive, bool(info["sub_task_success"]), float(info["progress"]),
                               self.progress)  # eq. 3
        label = self.learning_step.label(reward, next_max_q)  # eq. 2
        self.learning_step.learn(p.color, p.height, p.prev_q, p.primitive, p.rotation, p.row, p.col, label)


class DemonstrationPolicy:
    """A demonstration-trained PAC-RoManNet, greedy, one primitive a step. The pick-place kind: with nothing held,
    PickNet's pick; holding, PlaceNet's place on the observation the pick was chosen from, fed its map. The push
    kind: PushNet's push."""

    explored = False

    def __init__(self, model: ModelConfig, imitation: ImitationConfig, kind: Kind, rotations: int,
                 weights: dict[str, torch.Tensor]) -> None:
        self.model = build_model(model, rotations, kind)
        self.kind, self.imitation, self.rotations, self.weights = kind, imitation, rotations, weights
        self.pick: tuple[dict[str, Any], torch.Tensor, int] | None = None

    @classmethod
    def from_run(cls, run_dir: Path, env: gym.Env, imitation: ImitationConfig | None = None) -> DemonstrationPolicy:
        """The latest checkpoint of a ``train-demos`` run's folder; R from the environment's actions, the kind from
        its task's primitives, which must be the kind the run learned. ``imitation``: the settings it decides
        with, of which only ``decision`` and ``decision_norm`` are taken (the rest is what the run learned);
        None: the run's own."""
        model, saved = _saved_sections(run_dir, "imitation", ImitationConfig)
        imitation = saved if imitation is None else replace(saved, decision=imitation.decision,
                                                            decision_norm=imitation.decision_norm)
        primitives = env.unwrapped.task.primitives
        kind = task_kind(primitives)
        checkpoint = load_checkpoint(run_dir)
        learned = learned_kind(checkpoint)
        if learned != kind:  # checked before the weights, whose differences would not name the kinds
            raise RomannetError(f"{run_dir} learned the {learned} kind from its demonstrations, but this task's "
                                f"primitives ({', '.join(primitives)}) call for the {kind} kind: evaluate it on a "
                                "task of its own kind")
        policy = cls(model, imitation, kind, action_rotations(env.action_space), checkpoint.model)
        problem = model_difference(checkpoint.model, policy.model.state_dict())
        if problem is not None:
            raise RomannetError(f"the checkpoint in {run_dir} was saved for a different model: {problem}")
        return policy

    def reset(self, seed: int) -> None:
        """Restore the trained weights and forget the last pick."""
        self.model.load_state_dict(self.weights)
        self.pick = None

    def act(self, observation: dict[str, Any], info: dict[str, Any]) -> np.ndarray:
        mode = self.model.training
        decision_mode(self.model, self.imitation.decision_norm)
        with torch.no_grad():
            if self.kind == "push":
                action = [PUSH, *self._greedy(push_maps(self.model, *_batch(observation))[0])]
            elif observation["holding"] and self.pick is not None:
                seen, pick_q, pick_rotation = self.pick
                action, self.pick = [PLACE, *self._place(seen, pick_q, pick_rotation)], None
            else:
                pick, pick_q = self._pick(observation)
                self.pick = (observation, pick_q, pick[0])
                action = [PICK, *pick]
        self.model.train(mode)
        return np.array(action, dtype=np.int64)

    def _pick(self, observation: dict[str, Any]) -> tuple[tuple[int, int, int], torch.Tensor]:
        """The greedy pick (rotation, row, column) and PlaceNet's input from its map."""
        q = pick_maps(self.model, *_batch(observation), self.imitation.rotate_pick)[0]
        pick = self._greedy(q)
        return pick, pick_q_input(q[pick[0]])

    def _place(self, observation: dict[str, Any], pick_q: torch.Tensor, pick_rotation: int) -> tuple[int, int, int]:
        """The greedy place (absolute rotation, row, column) on the pick's observation and map."""
        rotation, row, col = self._greedy(place_maps(self.model, *_batch(observation), pick_q[None])[0])
        if not self.imitation.rotate_pick:  # PlaceNet learned the rotation relative to the pick's
            rotation = (rotation + pick_rotation) % self.rotations
        return rotation, row, col

    def _greedy(self, logits: torch.Tensor) -> tuple[int, int, int]:
        """(rotation, row, column) on (R, H, W) logits by the settings' decision rule."""
        return greedy_cell(logits, self.imitation.decision)


def read_run_config(run_dir: Path) -> dict[str, Any]:
    """A training run folder's saved config.json, as a dict."""
    config_path = run_dir / "config.json"
    if not config_path.exists():
        raise RomannetError(f"{run_dir} is not a training run (no config.json)")
    try:
        saved = json.loads(config_path.read_text())
    except json.JSONDecodeError as exc:
        raise RomannetError(f"{config_path} is not valid JSON: {exc}") from None
    if not isinstance(saved, dict):
        raise RomannetError(f"{config_path} does not hold a configuration table")
    return saved


def _saved_sections(run_dir: Path, section: str, config_type: type[T]) -> tuple[ModelConfig, T]:
    """The model's section and the learner's ``section`` of a run folder's saved config.json."""
    saved = read_run_config(run_dir)
    return build(ModelConfig, saved.get("model", {}), "model"), build(config_type, saved.get(section, {}), section)


def _batch(observation: dict[str, Any]) -> tuple[torch.Tensor, torch.Tensor]:
    """One observation as a batch of one: (1, H, W, 3) colour and (1, H, W) height."""
    return torch.as_tensor(observation["color"])[None], torch.as_tensor(observation["height"])[None]

