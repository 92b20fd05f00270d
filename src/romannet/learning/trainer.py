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
continues exactly as an uninterrupted one (on the CPU; a GPU's kernels need not repeat their arithmetic exactly).

The networks run on ``device`` (``romannet.devices``; ``auto``: CUDA if available); the replay and the
observations stay in host memory, and checkpoints are written from it, so a run moves between devices freely.

The decision cycle is learning/agent.py's `Agent` (decide, learn on the previous transition, explore, reward),
written once for the Trainer, the actors of ``romannet train --actors N`` (learning/actors.py) and the
evaluation's greedy policy; the label and the SGD step are learning/step.py's. The Trainer adds what is its own:
what step 2 does with a transition (`learn`: the label, the SGD step, the LAE update, replay) and checkpoints.
"""

from __future__ import annotations

from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
import torch

from romannet.devices import cuda_rng_state, resolve_device, restore_cuda_rng_state
from romannet.envs.manipulation import ManipulationEnv
from romannet.learning.agent import Agent, Pending, Rollout, build_model, make_exploration
from romannet.learning.checkpoint import Checkpoint, load_checkpoint, save_checkpoint
from romannet.learning.config import LearningConfig, ModelConfig
from romannet.learning.replay import RankBasedReplay
from romannet.learning.runs import LOG_NAME, IterativeRun, truncate_log
from romannet.learning.step import LearningStep, restore_scaler, scaler_state
from romannet.sim import PRIMITIVES
from romannet.sim.actions import PixelAction

#: Training scenes come from seeds at and above this; evaluation uses seeds 0, 1, 2, ... (``--seed`` + k).
TRAINING_SEED_BASE = 1_000_000_000


class Trainer(IterativeRun):
    """One training run of PAC-RoManNet (or an ablation) on one environment, writing into ``run_dir``, its networks
    on ``device`` (``romannet.devices.resolve_device``: ``auto``, ``cpu``, ``cuda``, ``cuda:N``, ``mps``).

    ``learning_step`` (learning/step.py) holds the optimiser and takes the SGD steps; the Trainer adds the replay
    buffer, the exploration update and the checkpoints.
    """

    def __init__(self, env: ManipulationEnv, model: ModelConfig, learning: LearningConfig, run_dir: Path,
                 device: str | torch.device = "auto") -> None:
        self.device = resolve_device(device)
        torch.manual_seed(learning.seed)  # before the model is built: its initial weights follow the seed
        self.env, self.learning, self.run_dir = env, learning, run_dir
        self.model = build_model(model, env, self.device)
        self.exploration = make_exploration(learning)
        self.rng = np.random.default_rng([learning.seed, 1])  # exploration's draws and replay's
        self.agent = Agent(self.model, learning, self.learn, self.exploration, self.rng,
                           env.action_grid.grid.resolution, training=True)
        self.rollout = Rollout(env, self.agent, self.trial_seed)
        self.learning_step = LearningStep(self.model, learning, env.action_grid)
        self.replay = RankBasedReplay(learning.replay_capacity)
        self.iteration = 0
        self.recent: dict[str, deque[bool]] = {p: deque(maxlen=learning.recent_window) for p in PRIMITIVES}

    @property
    def checkpoint_every(self) -> int:
        return self.learning.checkpoint_every

    def trial_seed(self, trial: int) -> int:
        """Training trials draw their scenes from seeds of their own, never those of evaluation (0, 1, ...)."""
        return TRAINING_SEED_BASE + self.learning.seed * 1_000_003 + trial

    # -- the paper's algorithm ---------------------------------------------------------------------------

    def prepare(self) -> None:
        self.rollout.prepare()

    def step(self) -> dict[str, Any]:
        """One training iteration: decide, learn on the previous transition, explore, act, reward."""
        row = self.rollout.step(self.iteration)
        self.recent[row["primitive"]].append(row["X"])
        self.iteration += 1
        return row

    def learn(self, pending: Pending, next_max_q: float) -> dict[str, float]:
        """Step 2: label a transition (eq. 2), train on it, update exploration (LAE, eq. 8), replay one."""
        label = self.learning_step.label(pending.reward, next_max_q)  # eq. 2
        loss, _ = self.learning_step.learn(pending.color, pending.height, pending.prev_q, pending.action, label)
        self.exploration.update(loss)  # LAE eq. 7-8 (the epsilon-greedy baselines only count the step)
        maps = {"color": pending.color, "height": pending.height, "prev_q": pending.prev_q}
        self.replay.add(pending.iteration, pending.action, pending.success, label, pending.prediction, maps)
        for _ in range(self.learning.replays_per_iteration):  # stochastic rank-based prioritized replay
            index = self.replay.sample(pending.action.primitive, pending.success, self.rng,
                                       exclude_iteration=pending.iteration)
            if index is None:
                break
            past = self.replay.get(index)
            _, prediction = self.learning_step.learn(past.payload["color"], past.payload["height"],
                                                     past.payload["prev_q"], past.action, past.label)
            self.replay.update_prediction(index, prediction)
        return {"label": label, "loss": loss}

    # -- the progress bar, checkpoints -----------------------------------------------------------------

    def recent_success(self, primitive: str) -> float | None:
        """Success rate of the last ``recent_window`` actions of ``primitive`` (None before the first)."""
        outcomes = self.recent[primitive]
        return sum(outcomes) / len(outcomes) if outcomes else None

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
                                torch_rng=torch.get_rng_state(), cuda_rng=cuda_rng_state(self.device))
        return save_checkpoint(self.run_dir, checkpoint)

    def checkpoint_contents(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """The checkpoint's arrays (replay, previous-action Q, pending maps) and JSON state, beside the weights."""
        agent = self.agent
        arrays = {f"replay.{k}": v for k, v in self.replay.state_dict().items()}
        if agent.prev_q is not None:
            arrays["prev_q"] = agent.prev_q
        state: dict[str, Any] = {
            "iteration": self.iteration,
            "trial": self.rollout.trial,
            "trial_actions": self.rollout.trial_actions,
            "exploration": self.exploration.state_dict(),
            "rng": self.rng.bit_generator.state,
            "recent": {p: [bool(v) for v in d] for p, d in self.recent.items()},
            "pending": None,
        }
        scaler_state(self.learning_step.scaler, state)
        if agent.pending is not None:
            pending = agent.pending
            for name in ("color", "height", "prev_q"):
                arrays[f"pending.{name}"] = getattr(pending, name)
            action = pending.action
            state["pending"] = {"iteration": pending.iteration, "primitive": action.primitive,
                                "rotation": action.rotation, "row": action.row, "col": action.col,
                                "reward": pending.reward, "success": pending.success,
                                "prediction": pending.prediction}
        return arrays, state

    def resume(self) -> None:
        """Continue from the latest checkpoint in ``run_dir``: replay the current trial's actions."""
        checkpoint = self.restore_learning()
        state, arrays = checkpoint.state, checkpoint.arrays
        self.rollout.rebuild(int(state["trial"]), state["trial_actions"])
        self.agent.prev_q = arrays.get("prev_q")
        if state["pending"] is not None:
            saved = dict(state["pending"])
            action = PixelAction(saved.pop("primitive"), saved.pop("rotation"), saved.pop("row"), saved.pop("col"))
            self.agent.pending = Pending(color=arrays["pending.color"], height=arrays["pending.height"],
                                         prev_q=arrays["pending.prev_q"], action=action, **saved)

    def restore_learning(self) -> Checkpoint:
        """Load the latest checkpoint's weights, optimiser, replay, exploration, random states, success window and
        iteration (the log is cut back to it); returns the checkpoint, whose trial the caller rebuilds."""
        checkpoint = load_checkpoint(self.run_dir, expected_model=self.model.state_dict())
        self.model.load_state_dict(checkpoint.model)
        self.learning_step.optimizer.load_state_dict(checkpoint.optimizer)
        restore_scaler(self.learning_step.scaler, checkpoint.state)
        self.replay.load_state_dict({k.removeprefix("replay."): v for k, v in checkpoint.arrays.items()
                                     if k.startswith("replay.")})
        state = checkpoint.state
        self.exploration.load_state_dict(state["exploration"])
        self.rng.bit_generator.state = state["rng"]
        for primitive, outcomes in state["recent"].items():
            self.recent[primitive].extend(outcomes)
        self.iteration = int(state["iteration"])
        torch.set_rng_state(checkpoint.torch_rng)
        restore_cuda_rng_state(self.device, checkpoint.cuda_rng)
        truncate_log(self.run_dir / LOG_NAME, self.iteration)
        return checkpoint
