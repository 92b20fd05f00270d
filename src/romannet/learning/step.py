"""One learning step of trial-and-error PAC-RoManNet, shared by the training run and the evaluation.

Given an executed action and its outcome:

* the reward: the TPG task-progress reward R_tp = W(Phi) X P (eq. 3), 0 on progress reversal, or X for the
  baseline method (`action_reward`, a free function: the actors of ``romannet train --actors N`` reward their
  actions without learning);
* the label: the expected reward of eq. 2, bootstrapped with the next state's greedy Q (eta = 1 only where the
  reward was positive);
* one SGD step on the executed rotation's map: the label spread by the TPG Gaussian (eq. 4-6), or the executed
  pixel alone for the baseline, and the robust loss over that labelled region.

`LearningStep` holds the model, its optimiser (with the grad scaler of float16 networks) and what the label maps
need. The model may sit on any device; the label maps are made on the host and only the labelled cells move to it,
and the loss and the prediction come back in one transfer. learning/trainer.py's `Trainer` learns with it in step 2
of every iteration, adding replay, exploration and checkpoints; the evaluation's `GreedyPolicy`
(evaluation/policies.py) learns with it within an evaluation trial, as the paper's evaluation does, with a fresh
optimiser every trial.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch

from romannet.devices import fetch
from romannet.learning.config import LearningConfig
from romannet.learning.rewards import (
    anisotropic_gaussian,
    baseline_reward,
    expected_reward,
    task_progress_reward,
    tpg_reward_map,
)
from romannet.learning.robust_loss import masked_mean_robust_loss
from romannet.models import PACRoManNet
from romannet.sim.actions import ActionGrid, PixelAction


def make_optimizer(model: PACRoManNet, learning: LearningConfig) -> torch.optim.SGD:
    """SGD with momentum and weight decay, as RoManNet."""
    return torch.optim.SGD(model.parameters(), lr=learning.learning_rate, momentum=learning.momentum,
                           weight_decay=learning.weight_decay)


#: Where a checkpoint's state keeps the grad scaler of float16 networks.
SCALER_KEY = "grad_scaler"


def make_grad_scaler(model: PACRoManNet) -> torch.amp.GradScaler:
    """The loss scaling of the model's precision: float16 gradients underflow unless the loss is scaled up (and the
    step skipped where they overflow), so float16 networks get an enabled grad scaler on their device; the others a
    disabled one, which passes the loss and the step through unchanged. Before torch 2.3 (which made the scaler
    device-generic) only CUDA's exists, so float16 on another device learns there without loss scaling."""
    enabled = model.precision == "float16"
    if hasattr(torch.amp, "GradScaler"):
        return torch.amp.GradScaler(model.device.type, enabled=enabled)
    return torch.cuda.amp.GradScaler(enabled=enabled and model.device.type == "cuda")


def scaler_state(scaler: torch.amp.GradScaler, state: dict[str, Any]) -> None:
    """Keep an enabled grad scaler's loss scale in a checkpoint's ``state`` (a disabled one has none)."""
    if scaler.is_enabled():
        state[SCALER_KEY] = scaler.state_dict()


def restore_scaler(scaler: torch.amp.GradScaler, state: dict[str, Any]) -> None:
    """Put back the loss scale ``scaler_state`` kept (a run of another precision has none, or needs none)."""
    if SCALER_KEY in state and scaler.is_enabled():
        scaler.load_state_dict(state[SCALER_KEY])


def action_reward(learning: LearningConfig, primitive: str, success: bool, progress: float,
                  previous_progress: float) -> float:
    """The reward of one executed action: R_tp = W(Phi) X P (eq. 3), 0 on progress reversal, for TPG methods;
    X for the baseline (VPG's, blind to reversal). ``progress`` and ``previous_progress`` are P in [0, 1] after
    and before the action."""
    if learning.method == "baseline":
        return baseline_reward(success)
    return task_progress_reward(learning.tpg.weight(primitive), success, progress, previous_progress,
                                learning.tpg.progress_offset)


class LearningStep:
    """The model, its SGD optimiser (`make_optimizer`) and grad scaler (`make_grad_scaler`), and what the label maps
    need: the environment's action grid (the maps' shape (H, W), the R rotations) and the TPG sigmas (sigma_x,
    sigma_y) in pixels at its resolution."""

    def __init__(self, model: PACRoManNet, learning: LearningConfig, action_grid: ActionGrid) -> None:
        self.model, self.learning, self.action_grid = model, learning, action_grid
        self.sigmas_px = learning.tpg.sigmas_px(action_grid.grid.resolution)
        self.reset_optimizer()

    def reset_optimizer(self) -> None:
        """A fresh optimiser (no momentum yet) on the model's parameters, and a fresh grad scaler."""
        self.optimizer = make_optimizer(self.model, self.learning)
        self.scaler = make_grad_scaler(self.model)

    def label(self, reward: float, next_max_q: float) -> float:
        """The label of an action of reward ``reward`` whose next state's greedy Q is ``next_max_q`` (0 across the
        end of a trial): the expected reward of eq. 2, never below 0."""
        return max(0.0, expected_reward(reward, float(next_max_q), self.learning.gamma))  # eq. 2

    def learn(self, color: np.ndarray, height: np.ndarray, prev_q: np.ndarray, action: PixelAction,
              label: float) -> tuple[float, float]:
        """One SGD step on the executed rotation's map; returns (loss, prediction at the executed pixel).

        color: (H, W, 3) uint8; height: (H, W) float32 metres; prev_q: (H, W) float32, the previous-action Q input
        the action was decided with; action: the executed action.
        """
        self.model.train()
        prediction = self.model.forward_rotation(color[None], height[None], prev_q[None], action.primitive,
                                                 action.rotation)[0]
        label_map, mask = self.label_region(label, action)
        loss = masked_mean_robust_loss(prediction, torch.from_numpy(label_map), torch.from_numpy(mask),
                                       self.learning.loss_alpha, self.learning.loss_scale)
        self.optimizer.zero_grad()
        self.scaler.scale(loss).backward()
        self.scaler.step(self.optimizer)
        self.scaler.update()
        loss, predicted = fetch(loss, prediction[action.row, action.col])
        return float(loss), float(predicted)

    def label_region(self, label: float, action: PixelAction) -> tuple[np.ndarray, np.ndarray]:
        """The label map (H, W) float32 and the labelled region (H, W) bool of one executed action.

        TPG methods: R_tpg = max(spike, spike * G) (eq. 4-6) with the label as the spike, G's x axis along the
        gripper at the executed rotation; the region is where G is within ``label_sigmas`` standard deviations.
        The baseline: the executed pixel only (VPG).
        """
        shape, cell = self.action_grid.shape, (action.row, action.col)
        if self.learning.method == "baseline":
            mask = np.zeros(shape, dtype=bool)
            mask[cell] = True
            return np.where(mask, np.float32(label), np.float32(0.0)), mask
        theta = self.action_grid.theta(action.rotation, action.primitive)
        sigma_x, sigma_y = self.sigmas_px
        tpg = self.learning.tpg
        label_map = tpg_reward_map(label, shape, cell, theta, sigma_x, sigma_y, tpg.normalisation)
        region = anisotropic_gaussian(shape, cell, theta, sigma_x, sigma_y, "peak")
        mask = region >= math.exp(-(self.learning.label_sigmas**2) / 2)
        return label_map.astype(np.float32), mask
