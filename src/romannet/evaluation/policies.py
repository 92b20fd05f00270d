"""The evaluation's policies of trained PAC-RoManNets: greedy, deterministic, their weights restored for every
trial (the paper's evaluation), the previous action's Q map fed back as during training.

``GreedyPolicy`` runs a ``romannet train`` run (trial and error) with the learning layer's agent (learning/agent.py),
learning within a trial with the training run's learning step (learning/step.py); ``DemonstrationPolicy`` a
``romannet train-demos`` run (the pick-place kind: greedy pick, then the place conditioned on the pick's map, both
on the pre-pick observation; the push kind: greedy push), and ``TransporterPolicy`` one of the Transporter Networks
baseline (``imitation.learner = "transporter"``). ``load_run_policy`` builds any of them from a run's folder.

Each runs its networks on a device of its own (``device``: ``auto``, ``cpu``, ``cuda``, ...), whatever device the
run was trained on: the weights are loaded from the host (``romannet.learning.checkpoint``).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch

from romannet.devices import resolve_device
from romannet.envs.manipulation import ManipulationEnv
from romannet.envs.policies import Policy
from romannet.errors import RomannetError
from romannet.learning.agent import Agent, Pending, build_model, decision_mode, forget_failures
from romannet.learning.checkpoint import load_checkpoint, model_difference
from romannet.learning.config import ImitationConfig, LearningConfig, ModelConfig, TransporterConfig
from romannet.learning.demos import action_rotations
from romannet.learning.imitation import (
    Kind,
    greedy_cell,
    learned_kind,
    pick_maps,
    place_input,
    place_maps,
    push_maps,
    task_kind,
)
from romannet.learning.imitation import build_model as build_demonstration_model
from romannet.learning.step import LearningStep
from romannet.learning.transporter import build_transporter, place_logits
from romannet.sim.actions import PixelAction
from romannet.typed_config import build


class GreedyPolicy:
    """arg max over the allowed networks' Q maps; ``last_q`` keeps the maps of the last decision.

    With ``learning.learn_while_evaluating`` (the default) the policy also learns within a trial as the paper's
    evaluation does: before each decision it trains once on the previous action's outcome, the label of eq. 2
    bootstrapped with this state's greedy Q and spread as in training (the training run's method and settings;
    no exploration, no replay): the agent's step 2 is the Trainer's learning step (learning/step.py) alone.
    ``reset`` restores the trained weights, a fresh optimiser and the torch random state from the trial's seed,
    so a trial's actions depend on its seed only, in any order or process.
    """

    explored = False
    #: The training iteration of the run's checkpoint the weights come from (None: weights from elsewhere).
    iteration: int | None = None

    def __init__(self, env: ManipulationEnv, model: ModelConfig, weights: dict[str, torch.Tensor],
                 learning: LearningConfig | None = None, device: str | torch.device = "auto") -> None:
        self.learning = learning or LearningConfig()
        # Unseeded: ``reset`` replaces the initial weights with ``weights`` before any use.
        self.model = build_model(model, env, resolve_device(device))
        self.learning_step = LearningStep(self.model, self.learning, env.action_grid)
        self.agent = Agent(self.model, self.learning, self.learn_within_trial,
                           resolution=env.action_grid.grid.resolution)
        self.weights = weights

    @classmethod
    def from_run(cls, run_dir: Path, env: ManipulationEnv, learning: LearningConfig | None = None,
                 saved: dict[str, Any] | None = None, device: str | torch.device = "auto",
                 iteration: int | None = None) -> GreedyPolicy:
        """The latest checkpoint of a training run's folder, or its kept one of ``iteration`` (its config.json, or
        ``saved`` when already read, says the model, and the learning settings unless ``learning`` is given), on
        ``device``."""
        saved = read_run_config(run_dir) if saved is None else saved
        policy = cls(env, _section(saved, "model", ModelConfig), {},
                     learning or _section(saved, "learning", LearningConfig), device)
        checkpoint = load_checkpoint(run_dir, expected_model=policy.model.state_dict(), iteration=iteration)
        policy.weights, policy.iteration = checkpoint.model, checkpoint.iteration
        return policy

    @property
    def last_q(self) -> dict[str, torch.Tensor]:
        """The Q maps {primitive: (R, H, W)} of the last decision."""
        return self.agent.last_q

    def reset(self, seed: int) -> None:
        """Restore the trained weights and a fresh optimiser, seed the learning step's dropout by the trial,
        and forget the previous action."""
        self.model.load_state_dict(self.weights)
        self.learning_step.reset_optimizer()
        torch.manual_seed(seed)
        self.agent.start_trial()

    def act(self, observation: dict[str, Any], info: dict[str, Any]) -> PixelAction:
        if self.agent.pending is not None:
            self.agent.reward(info)  # step 5 of the previous action, whose outcome (X, P) ``info`` reports
        return self.agent.act(observation, info).action

    def learn_within_trial(self, pending: Pending, next_max_q: float) -> None:
        """The agent's step 2 in an evaluation: one learning step on the previous action (eq. 2), if enabled;
        nothing is logged of it."""
        if self.learning.learn_while_evaluating:
            label = self.learning_step.label(pending.reward, next_max_q)  # eq. 2
            self.learning_step.learn(pending.color, pending.height, pending.prev_q, pending.action, label)


#: The ``ImitationConfig`` settings an evaluation decides with, whatever the run's saved ones say.
DECISION_SETTINGS = ("decision", "decision_norm", "failure_memory", "memory_radius_m")


class DemonstrationPolicy:
    """A demonstration-trained PAC-RoManNet, greedy, one primitive a step. The pick-place kind: with nothing held,
    PickNet's pick; holding, PlaceNet's place on the observation the pick was chosen from, fed its map or its mark
    (or, a transport PlaceNet, scored around its cell). The push kind: PushNet's push."""

    explored = False
    #: The run's configuration section that says its networks, and its type.
    model_section: tuple[str, type[Any]] = ("model", ModelConfig)
    #: The training iteration of the run's checkpoint the weights come from (None: weights from elsewhere).
    iteration: int | None = None

    def __init__(self, model: Any, imitation: ImitationConfig, kind: Kind, rotations: int,
                 weights: dict[str, torch.Tensor], device: str | torch.device = "auto",
                 resolution: float | None = None) -> None:
        if imitation.failure_memory and resolution is None:
            raise RomannetError("imitation.failure_memory needs the map's resolution (metres a cell)")
        self.model = self.build(model, rotations, kind, resolve_device(device), imitation)
        self.kind, self.imitation, self.rotations, self.weights = kind, imitation, rotations, weights
        self.resolution = resolution
        #: The last pick's observation, what its place is conditioned on, its rotation and its cell.
        self.pick: tuple[dict[str, Any], Any, int, tuple[int, int]] | None = None
        self.failed: list[tuple[int, int]] = []  # cells of the picks that held nothing since the last that held

    @staticmethod
    def build(model: ModelConfig, rotations: int, kind: Kind, device: torch.device,
              imitation: ImitationConfig) -> torch.nn.Module:
        """The networks the run learned (with ``imitation``'s settings), on ``device``."""
        return build_demonstration_model(model, rotations, kind, device, imitation)

    @classmethod
    def from_run(cls, run_dir: Path, env: gym.Env, imitation: ImitationConfig | None = None,
                 saved: dict[str, Any] | None = None, device: str | torch.device = "auto",
                 iteration: int | None = None) -> DemonstrationPolicy:
        """The latest checkpoint of a ``train-demos`` run's folder, or its kept one of ``iteration`` (its
        config.json, or ``saved`` when already read), on ``device``; R from the environment's actions, the kind
        from its task's primitives, which must be the kind the run learned. ``imitation``: the settings it decides
        with, of which only the ``DECISION_SETTINGS`` are taken (the rest is what the run learned); None: the run's
        own."""
        saved = read_run_config(run_dir) if saved is None else saved
        learned_settings = _section(saved, "imitation", ImitationConfig)
        imitation = learned_settings if imitation is None else replace(
            learned_settings, **{name: getattr(imitation, name) for name in DECISION_SETTINGS})
        primitives = env.unwrapped.task.primitives
        kind = task_kind(primitives)
        checkpoint = load_checkpoint(run_dir, iteration=iteration)
        learned = learned_kind(checkpoint)
        if learned != kind:  # checked before the weights, whose differences would not name the kinds
            raise RomannetError(f"{run_dir} learned the {learned} kind from its demonstrations, but this task's "
                                f"primitives ({', '.join(primitives)}) call for the {kind} kind: evaluate it on a "
                                "task of its own kind")
        policy = cls(_section(saved, *cls.model_section), imitation, kind, action_rotations(env.action_space),
                     checkpoint.model, device, _map_resolution(env))
        problem = model_difference(checkpoint.model, policy.model.state_dict())
        if problem is not None:
            raise RomannetError(f"the checkpoint in {run_dir} was saved for a different model: {problem}")
        policy.iteration = checkpoint.iteration
        return policy

    def reset(self, seed: int) -> None:
        """Restore the trained weights and forget the last pick and the failed ones."""
        self.model.load_state_dict(self.weights)
        self.pick, self.failed = None, []

    def act(self, observation: dict[str, Any], info: dict[str, Any]) -> PixelAction:
        mode = self.model.training
        decision_mode(self.model, self.imitation.decision_norm)
        with torch.no_grad():
            if self.kind == "push":
                action = PixelAction("push", *self._greedy(self._push_logits(observation)))
            elif observation["holding"] and self.pick is not None:
                seen, condition, pick_rotation, _ = self.pick
                action = PixelAction("place", *self._place(seen, condition, pick_rotation))
                self.pick, self.failed = None, []
            else:
                if self.pick is not None and self.imitation.failure_memory:  # the last pick held nothing
                    self.failed.append(tuple(self.pick[3]))
                pick, condition = self._pick(observation)
                self.pick = (observation, condition, pick[0], pick[1:])
                action = PixelAction("pick", *pick)
        self.model.train(mode)
        return action

    def _remembered(self, logits: torch.Tensor) -> torch.Tensor:
        """(R, H, W) pick ``logits`` with -inf within ``memory_radius_m`` of each failed pick's cell, at every
        rotation, unless that would leave no cell (``ImitationConfig.failure_memory``)."""
        if not self.failed:
            return logits
        failed = [PixelAction("pick", rotation, row, col) for row, col in self.failed
                  for rotation in range(logits.shape[0])]
        return forget_failures({"pick": logits}, failed, self.imitation.memory_radius_m / self.resolution)["pick"]

    def _push_logits(self, observation: dict[str, Any]) -> torch.Tensor:
        """PushNet's (R, H, W) logits."""
        return push_maps(self.model, *_batch(observation))[0]

    def _pick(self, observation: dict[str, Any]) -> tuple[tuple[int, int, int], torch.Tensor | tuple[int, int]]:
        """The greedy pick (rotation, row, column) and what PlaceNet is conditioned on (``place_input``)."""
        q = pick_maps(self.model, *_batch(observation), self.imitation.rotate_pick)[0]
        pick = self._greedy(self._remembered(q))
        return pick, place_input(q[pick[0]], pick[1:], self.imitation.place_condition)

    def _place(self, observation: dict[str, Any], condition: torch.Tensor | tuple[int, int],
               pick_rotation: int) -> tuple[int, int, int]:
        """The greedy place (absolute rotation, row, column) on the pick's observation, conditioned on
        ``condition`` (``place_input``)."""
        rotation, row, col = self._greedy(place_maps(self.model, *_batch(observation), condition)[0])
        if self.model.place_crop or not self.imitation.rotate_pick:  # learned relative to the pick's rotation
            rotation = (rotation + pick_rotation) % self.rotations
        return rotation, row, col

    def _greedy(self, logits: torch.Tensor) -> tuple[int, int, int]:
        """(rotation, row, column) on (R, H, W) logits by the settings' decision rule."""
        return greedy_cell(logits, self.imitation.decision)


class TransporterPolicy(DemonstrationPolicy):
    """A demonstration-trained Transporter (romannet/learning/transporter.py), greedy: the attention's pick at yaw
    0, then the transport's place around the picked cell on the observation the pick was chosen from, at its
    rotation relative to the pick's; or the push attention's push."""

    model_section = ("transporter", TransporterConfig)

    @staticmethod
    def build(model: TransporterConfig, rotations: int, kind: Kind, device: torch.device,
              imitation: ImitationConfig) -> torch.nn.Module:
        return build_transporter(model, rotations, kind, device)

    def _push_logits(self, observation: dict[str, Any]) -> torch.Tensor:
        return self.model.attention(*_batch(observation), "push")[0]

    def _pick(self, observation: dict[str, Any]) -> tuple[tuple[int, int, int], tuple[int, int]]:
        """The greedy pick (0, row, column) and its cell, which the place's query window is cut around."""
        pick = self._greedy(self._remembered(self.model.attention(*_batch(observation))[0]))
        return pick, pick[1:]

    def _place(self, observation: dict[str, Any], cell: tuple[int, int], pick_rotation: int) -> tuple[int, int, int]:
        """The greedy place (absolute rotation, row, column) around the picked cell."""
        rotation, row, col = self._greedy(place_logits(self.model, *_batch(observation), cell))
        return (rotation + pick_rotation) % self.rotations, row, col


def _map_resolution(env: gym.Env) -> float | None:
    """The environment's map resolution (metres a cell), None for one without an action grid (a test's)."""
    grid = getattr(env.unwrapped, "action_grid", None)
    return None if grid is None else grid.grid.resolution


def load_run_policy(run_dir: Path, env: ManipulationEnv, learning: LearningConfig | None = None,
                    imitation: ImitationConfig | None = None, device: str | torch.device = "auto",
                    iteration: int | None = None) -> Policy:
    """The greedy policy of a training run's folder, of the kind its config.json says (read here, once), on
    ``device``, with the weights of its latest checkpoint or of its kept one of ``iteration``: ``learning``
    replaces a trial-and-error run's learning settings, ``imitation`` a demonstration-trained run's decision rule
    (None: the run's own)."""
    saved = read_run_config(run_dir)
    if saved.get("learner", "trial-and-error") == "demonstrations":
        transporter = saved.get("imitation", {}).get("learner") == "transporter"
        return (TransporterPolicy if transporter else DemonstrationPolicy).from_run(run_dir, env, imitation, saved,
                                                                                   device, iteration)
    return GreedyPolicy.from_run(run_dir, env, learning, saved, device, iteration)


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


def _section(saved: dict[str, Any], section: str, config_type: type[Any]) -> Any:
    """The ``section`` of a run folder's saved configuration, built as ``config_type``."""
    return build(config_type, saved.get(section, {}), section)


def _batch(observation: dict[str, Any]) -> tuple[torch.Tensor, torch.Tensor]:
    """One observation as a batch of one: (1, H, W, 3) colour and (1, H, W) height."""
    return torch.as_tensor(observation["color"])[None], torch.as_tensor(observation["height"])[None]
