"""Configuration of the networks and of learning by trial and error (the presets fill these)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from romannet.learning.rewards import TPGConfig

#: The ablation switches of the paper's Fig. 4: the reward and the exploration of each method.
METHODS = ("baseline", "tpg", "pac-romannet")


@dataclass(frozen=True)
class ModelConfig:
    """PAC-RoManNet's networks."""

    #: GR-ConvNet channel width ch (the paper: 32).
    channels: int = 32
    dropout: float = 0.1
    #: The previous action's Q map as an input (False: the RoManNet ablation, ``--no-prev-q``).
    use_prev_q: bool = True


@dataclass(frozen=True)
class LearningConfig:
    """Learning by trial and error: reward, labels, loss, exploration, replay, optimiser, checkpoints."""

    #: baseline: reward X, decaying epsilon-greedy; tpg: TPG reward, epsilon-greedy; pac-romannet: TPG + LAE.
    method: Literal["baseline", "tpg", "pac-romannet"] = "pac-romannet"
    iterations: int = 2000
    seed: int = 0
    # SGD as RoManNet.
    learning_rate: float = 1e-4
    momentum: float = 0.9
    weight_decay: float = 2e-5
    #: Discount of the future reward in eq. 2.
    gamma: float = 0.5
    tpg: TPGConfig = field(default_factory=TPGConfig)
    #: Barron's robust loss: alpha (1 = pseudo-Huber) and scale c, in reward units.
    loss_alpha: float = 1.0
    loss_scale: float = 1.0
    #: The labelled region around the executed pixel: where the TPG Gaussian is at least exp(-k^2 / 2) of its
    #: peak, k standard deviations (the baseline labels the executed pixel only, as VPG).
    label_sigmas: float = 2.0
    # LAE (eq. 7-9) and the epsilon-greedy baselines.
    initial_epsilon: float = 0.5
    lae_beta: float = 0.25
    lae_sigma: float = 0.33
    lae_alpha: float = 1.0
    lae_window: int = 10
    epsilon_decay: float = 0.99994
    epsilon_floor: float = 0.1
    #: The action candidates an exploring step draws from: the top k of each allowed network's Q maps.
    top_k: int = 10
    #: Stochastic rank-based prioritized replay: transitions kept, and replayed per iteration.
    replay_capacity: int = 2000
    replays_per_iteration: int = 1
    checkpoint_every: int = 100
    #: Batch norm at decisions: "batch" uses the statistics of the observation at hand, as the learning step
    #: does (VPG-style); "running" uses the running statistics (PyTorch's eval mode).
    decision_norm: Literal["batch", "running"] = "batch"
    #: Iterations over which the progress bar's success rates are taken.
    recent_window: int = 50
