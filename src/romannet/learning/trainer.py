"""Learning PAC-RoManNet by trial and error (the paper's section III), one iteration at a time.

Each iteration, top to bottom:

1. observe s_t and decide: run only the networks the state allows, all rotations in one batch, fed the colour
   and height maps and the previous action's Q map (zeros at the start of a trial);
2. learn on the previous transition: its expected-reward label (eq. 2) bootstraps with s_t's greedy Q value
   (eta = 1 only where the reward was positive); the label is spread by the TPG Gaussian (eq. 4-6) over the
   executed rotation's map and the robust loss is taken over that labelled region; then LAE (eq. 7-8) updates
   the exploration probability from the loss, and one transition drawn by stochastic rank-based prioritized
   replay is trained on again;
3. act: greedy, or with probability epsilon a uniform choice among the action candidates (eq. 9): the top k of
   each allowed network's Q maps (the paper leaves open how candidates spread over primitives; per network, an
   exploring step tries every primitive, which a single top k dominated by one network would not);
4. reward: the TPG task-progress reward R_tp = W(Phi) X P (eq. 3), or X for the baseline method.

A trial that ends (goal, cutoff, step cap) has its last transition learned at once with no future term, then a
new trial starts with seed ``1_000_000_000 + seed * 1_000_003 + trial``, apart from the evaluation's seeds.
Checkpoints hold the weights, optimiser, replay, the exploration and random-generator states and the current
trial's seed and actions; resuming replays those actions in the deterministic simulator, so a resumed run
continues exactly as an uninterrupted one.

Acting (steps 1, 3 and 4) is `Agent`'s; `Trainer` adds learning (step 2) in the same process. The reward, the
label and the SGD step are learning/step.py's, shared with the evaluation's `GreedyPolicy`; the Trainer adds
replay, exploration and checkpoints. The actors of ``romannet train --actors N`` (learning/actors.py) are Agents
that hand each transition to a learner instead.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from romannet.envs.manipulation import ManipulationEnv
from romannet.learning.checkpoint import Checkpoint, load_checkpoint, save_checkpoint
from romannet.learning.config import LearningConfig, ModelConfig
from romannet.learning.exploration import DecayingEpsilonGreedy, LossAdjustedExploration, choose_action
from romannet.learning.replay import RankBasedReplay
from romannet.learning.runs import LOG_NAME, IterativeRun, truncate_log
from romannet.learning.step import LearningStep, action_reward
from romannet.models import PACRoManNet, greedy_action, top_k_actions
from romannet.sim import PRIMITIVES

#: Training scenes come from seeds at and above this; evaluation uses seeds 0, 1, 2, ... (``--seed`` + k).
TRAINING_SEED_BASE = 1_000_000_000


@dataclass
class Pending:
    """The last executed transition, waiting for the next state's Q value to be labelled (eq. 2)."""

    iteration: int
    color: np.ndarray  # (H, W, 3) uint8
    height: np.ndarray  # (H, W) float32 metres
    prev_q: np.ndarray  # (H, W) float32: the Q map that was the input for this decision
    primitive: str
    rotation: int
    row: int
    col: int
    reward: float
    success: bool
    prediction: float  # Q at the executed pixel when it was chosen


def build_model(model: ModelConfig, env: ManipulationEnv) -> PACRoManNet:
    """PushNet / PickNet / PlaceNet for the task's primitives, R rotations as the environment's."""
    return PACRoManNet(channels=model.channels, rotations=env.rotations, use_prev_q=model.use_prev_q,
                       primitives=env.task.primitives, dropout=model.dropout, precision=model.precision)


def decision_mode(model: PACRoManNet, norm: str) -> None:
    """Dropout off; batch norm with the statistics of the observation at hand (``norm="batch"``, as the
    one-observation learning step normalises, and as VPG's nets run in training mode throughout) or with the
    running statistics (``"running"``, PyTorch's eval mode), which lag behind the weights early in a run."""
    model.train(norm == "batch")
    for module in model.modules():
        if isinstance(module, torch.nn.Dropout):
            module.eval()


def decide(model: PACRoManNet, observation: dict[str, Any], prev_q: np.ndarray | None,
           primitives: tuple[str, ...], norm: str = "batch") -> dict[str, torch.Tensor]:
    """Q maps {primitive: (R, H, W)} of the allowed networks for one observation (no gradients)."""
    mode = model.training
    decision_mode(model, norm)
    with torch.no_grad():
        q_maps = model(observation["color"][None], observation["height"][None],
                       None if prev_q is None else prev_q[None], primitives)
    model.train(mode)
    return {primitive: maps[0] for primitive, maps in q_maps.items()}


def make_exploration(learning: LearningConfig) -> LossAdjustedExploration | DecayingEpsilonGreedy:
    """LAE (eq. 7-8) for PAC-RoManNet, decaying epsilon-greedy for the baseline and TPG methods."""
    if learning.method == "pac-romannet":
        return LossAdjustedExploration(epsilon=learning.initial_epsilon, beta=learning.lae_beta,
                                       sigma=learning.lae_sigma, alpha=learning.lae_alpha, window=learning.lae_window)
    return DecayingEpsilonGreedy(start=learning.initial_epsilon, decay=learning.epsilon_decay,
                                 floor=learning.epsilon_floor)


class Agent:
    """Acting by trial and error on one environment: decide, act (eq. 9), reward (eq. 3), trial after trial.

    What becomes of a transition once its next state's greedy Q is known is up to `learn_pending`: the Trainer
    learns on it in this process, an actor of ``--actors`` hands it to the learner.
    """

    def __init__(self, env: ManipulationEnv, learning: LearningConfig, model: PACRoManNet,
                 exploration: LossAdjustedExploration | DecayingEpsilonGreedy, rng: np.random.Generator) -> None:
        self.env, self.config, self.model = env, learning, model
        self.exploration = exploration
        self.rng = rng
        self.iteration = 0
        self.trial = 0
        self.trial_actions: list[list[int]] = []
        self.pending: Pending | None = None
        self.prev_q: np.ndarray | None = None
        self.recent: dict[str, deque[bool]] = {p: deque(maxlen=learning.recent_window) for p in PRIMITIVES}
        self.observation: dict[str, Any] = {}
        self.progress = 0.0  # P of the current state, for the reversal rule of the TPG reward

    # -- the paper's algorithm ---------------------------------------------------------------------------

    def step(self) -> dict[str, Any]:
        """One training iteration: decide, learn on the previous transition, act. Returns its log row."""
        observation, allowed = self.observation, self.env.allowed_primitives()
        q_maps = decide(self.model, observation, self.prev_q, allowed, self.config.decision_norm)
        greedy = greedy_action(q_maps)
        learned = self.learn_pending(next_max_q=greedy[4])  # eq. 2 bootstraps with s_t's greedy Q
        # The action candidates: the top k of each allowed network's Q maps, so exploring tries every primitive.
        candidates = [action for primitive, maps in q_maps.items()
                      for action in top_k_actions({primitive: maps}, self.config.top_k)]
        epsilon = self.exploration.epsilon
        (primitive, rotation, row, col, q_value), explored = choose_action(candidates, greedy, epsilon, self.rng)
        action = np.array([PRIMITIVES.index(primitive), rotation, row, col], dtype=np.int64)
        next_observation, _, terminated, truncated, info = self.env.step(action)
        success, progress = bool(info["sub_task_success"]), float(info["progress"])
        reward = action_reward(self.config, primitive, success, progress, self.progress)  # eq. 3
        self.progress = progress
        self.pending = Pending(self.iteration, observation["color"], observation["height"], self._prev_q_input(),
                               primitive, rotation, row, col, reward, success, float(q_value))
        self.prev_q = q_maps[primitive][rotation].numpy().astype(np.float32)  # the previous-action Q input
        self.trial_actions.append(action.tolist())
        self.recent[primitive].append(success)
        x, y, theta = info["pose"]
        row_log = {
            "iteration": self.iteration, "trial": self.trial, "primitive": primitive, "rotation": rotation,
            "row": row, "col": col, "x": x, "y": y, "theta": theta, "X": success, "P": progress,
            "reward": reward, "prediction": float(q_value), "epsilon": epsilon, "explored": explored,
            "label": None, "loss": None, "done": bool(terminated), "trial_end": bool(terminated or truncated),
        }
        if learned is not None:
            row_log.update(label=learned["label"], loss=learned["loss"])
        self.iteration += 1
        if terminated or truncated:
            self.learn_pending(next_max_q=0.0)  # no future reward across the end of a trial
            self.start_trial(self.trial + 1)
        else:
            self.observation = next_observation
        return row_log

    def learn_pending(self, next_max_q: float) -> dict[str, float] | None:
        """Learn on the pending transition (if any), now that s_{t+1}'s greedy Q ``next_max_q`` is known."""
        raise NotImplementedError

    # -- trials ----------------------------------------------------------------------------------------------

    def trial_seed(self, trial: int) -> int:
        """Training trials draw their scenes from seeds of their own, never those of evaluation (0, 1, ...)."""
        return TRAINING_SEED_BASE + self.config.seed * 1_000_003 + trial

    def start_trial(self, trial: int) -> None:
        """Reset the environment for trial number ``trial``; the previous-action Q input starts at zeros."""
        self.trial = trial
        self.observation, info = self.env.reset(seed=self.trial_seed(trial))
        self.progress = float(info["progress"])
        self.trial_actions = []
        self.prev_q = None

    def _prev_q_input(self) -> np.ndarray:
        if self.prev_q is None:
            return np.zeros(self.env.bench.grid.shape, dtype=np.float32)
        return self.prev_q

    def prepare(self) -> None:
        """The first trial starts when the run does (a resumed run has rebuilt its current one)."""
        if not self.observation:
            self.start_trial(self.trial)

    def recent_success(self, primitive: str) -> float | None:
        """Success rate of the last ``recent_window`` actions of ``primitive`` (None before the first)."""
        outcomes = self.recent[primitive]
        return sum(outcomes) / len(outcomes) if outcomes else None


class Trainer(Agent, IterativeRun):
    """One training run of PAC-RoManNet (or an ablation) on one environment, writing into ``run_dir``.

    ``learning_step`` (learning/step.py) holds the optimiser and takes the SGD steps; the Trainer adds the replay
    buffer, the exploration update and the checkpoints.
    """

    def __init__(self, env: ManipulationEnv, model: ModelConfig, learning: LearningConfig, run_dir: Path) -> None:
        torch.manual_seed(learning.seed)  # before the model is built: its initial weights follow the seed
        super().__init__(env, learning, build_model(model, env), make_exploration(learning),
                         np.random.default_rng([learning.seed, 1]))
        self.run_dir = run_dir
        self.learning_step = LearningStep(self.model, learning, env)
        self.replay = RankBasedReplay(learning.replay_capacity)

    # -- learning (step 2) ---------------------------------------------------------------------------------

    def learn_pending(self, next_max_q: float) -> dict[str, float] | None:
        """Label the pending transition (eq. 2), train on it, update exploration (LAE, eq. 8), replay one."""
        pending, self.pending = self.pending, None
        if pending is None:
            return None
        label = self.learning_step.label(pending.reward, next_max_q)  # eq. 2
        loss, _ = self.learning_step.learn(pending.color, pending.height, pending.prev_q, pending.primitive,
                                           pending.rotation, pending.row, pending.col, label)
        self.exploration.update(loss)  # LAE eq. 7-8 (the epsilon-greedy baselines only count the step)
        payload = {"color": pending.color, "height": pending.height, "prev_q": pending.prev_q,
                   "action": np.array([pending.rotation, pending.row, pending.col], dtype=np.int64)}
        self.replay.add(pending.iteration, pending.primitive, pending.success, label, pending.prediction, payload)
        for _ in range(self.config.replays_per_iteration):  # stochastic rank-based prioritized replay
            index = self.replay.sample(pending.primitive, pending.success, self.rng,
                                       exclude_iteration=pending.iteration)
            if index is None:
                break
            past = self.replay.get(index)
            rotation, row, col = (int(v) for v in past.payload["action"])
            _, prediction = self.learning_step.learn(past.payload["color"], past.payload["height"],
                                                     past.payload["prev_q"], past.primitive, rotation, row, col,
                                                     past.label)
            self.replay.update_prediction(index, prediction)
        return {"label": label, "loss": loss}

    # -- the progress bar, checkpoints -----------------------------------------------------------------

    def scalars(self, row: dict[str, Any]) -> dict[str, float]:
        """The TensorBoard scalars of one iteration's log row."""
        values = {f"train/{key}": float(row[key]) for key in ("reward", "epsilon", "P")}
        values[f"success/{row['primitive']}"] = float(row["X"])
        if row["loss"] is not None:
            values["train/loss"] = row["loss"]
        return values

    def summary(self, row: dict[str, Any]) -> str:
        """The progress bar's text after one iteration: recent success rates per primitive, epsilon."""
        rates = [f"{primitive} {rate:.0%}" for primitive in self.env.task.primitives
                 if (rate := self.recent_success(primitive)) is not None]
        return f"{' '.join(rates)}  eps {row['epsilon']:.2f}"

    def save(self) -> Path:
        """Write a checkpoint of everything needed to continue exactly."""
        arrays, state = self.checkpoint_contents()
        checkpoint = Checkpoint(iteration=self.iteration, model=self.model.state_dict(),
                                optimizer=self.learning_step.optimizer.state_dict(), arrays=arrays, state=state,
                                torch_rng=torch.get_rng_state())
        return save_checkpoint(self.run_dir, checkpoint)

    def checkpoint_contents(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """The checkpoint's arrays (replay, previous-action Q, pending maps) and JSON state, beside the weights."""
        arrays = {f"replay.{k}": v for k, v in self.replay.state_dict().items()}
        if self.prev_q is not None:
            arrays["prev_q"] = self.prev_q
        state: dict[str, Any] = {
            "iteration": self.iteration,
            "trial": self.trial,
            "trial_actions": self.trial_actions,
            "exploration": self.exploration.state_dict(),
            "rng": self.rng.bit_generator.state,
            "recent": {p: [bool(v) for v in d] for p, d in self.recent.items()},
            "pending": None,
        }
        if self.pending is not None:
            pending = self.pending
            for name in ("color", "height", "prev_q"):
                arrays[f"pending.{name}"] = getattr(pending, name)
            state["pending"] = {k: getattr(pending, k) for k in (
                "iteration", "primitive", "rotation", "row", "col", "reward", "success", "prediction")}
        return arrays, state

    def resume(self) -> None:
        """Continue from the latest checkpoint in ``run_dir``: replay the current trial's actions."""
        checkpoint = self.restore_learning()
        state = checkpoint.state
        self.start_trial(int(state["trial"]))
        for action in state["trial_actions"]:  # the simulator is deterministic: this rebuilds the scene
            self.observation, _, _, _, info = self.env.step(np.array(action, dtype=np.int64))
            self.progress = float(info["progress"])
        self.trial_actions = [list(a) for a in state["trial_actions"]]
        self.prev_q = checkpoint.arrays.get("prev_q")
        if state["pending"] is not None:
            arrays = checkpoint.arrays
            self.pending = Pending(color=arrays["pending.color"], height=arrays["pending.height"],
                                   prev_q=arrays["pending.prev_q"], **state["pending"])

    def restore_learning(self) -> Checkpoint:
        """Load the latest checkpoint's weights, optimiser, replay, exploration, random states, success window and
        iteration (the log is cut back to it); returns the checkpoint, whose trial the caller rebuilds."""
        checkpoint = load_checkpoint(self.run_dir, expected_model=self.model.state_dict())
        self.model.load_state_dict(checkpoint.model)
        self.learning_step.optimizer.load_state_dict(checkpoint.optimizer)
        self.replay.load_state_dict({k.removeprefix("replay."): v for k, v in checkpoint.arrays.items()
                                     if k.startswith("replay.")})
        state = checkpoint.state
        self.exploration.load_state_dict(state["exploration"])
        self.rng.bit_generator.state = state["rng"]
        for primitive, outcomes in state["recent"].items():
            self.recent[primitive].extend(outcomes)
        self.iteration = int(state["iteration"])
        torch.set_rng_state(checkpoint.torch_rng)
        truncate_log(self.run_dir / LOG_NAME, self.iteration)
        return checkpoint

