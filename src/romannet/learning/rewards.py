"""Rewards of PAC-RoManNet: the expected reward (eq. 2), the task-progress reward and its Gaussian smoothing
(eq. 3-6, the TPG reward), and the ablation's binary reward.

Map convention (shared with the simulator): a map has shape (H, W); cell [i, j] covers the workspace point
x = -0.224 + (j + 0.5) res, y = -0.224 + (i + 0.5) res, so columns run along +x and rows along +y. A rotation
theta (radians) turns counter-clockwise from +x towards +y; the gripper's x axis at theta is
(cos theta, sin theta) in (x, y), that is (d_col, d_row) in the map.

Why the default normalisation is "peak", not the paper's
------------------------------------------------------
Eq. 4 writes the Gaussian as a probability density, G = 1 / (2 pi sigma_x sigma_y) exp(...), whose peak is
1 / (2 pi sigma_x sigma_y) with the sigmas in pixels. For sigma_x = 2 sigma_y = 4 px that peak is
1 / (2 pi 8) ~ 0.02; for this project's default (sigma_y = 0.01 m = 5 px at 0.002 m/px, sigma_x = 10 px) it
is 1 / (2 pi 50) ~ 0.003. Eq. 5 smooths the reward spike R_tp with G, so the smoothed map R_g is at most
0.02 R_tp, and eq. 6 then takes max(R_tp, R_g): the executed pixel keeps R_tp and every other pixel gets a
label a few hundredths of it or less, which the network cannot tell from zero. With the paper's
normalisation, then, only the executed pixel receives a meaningful label and the smoothing is nearly a no-op.
The "peak" normalisation scales G so that G(centre) = 1: R_g equals R_tp at the executed pixel and falls to
R_tp e^(-1/2) one sigma away along each gripper axis, so the pixels around the executed one get a usable
share of the reward, which is the point of smoothing the spike. Both are available; "peak" is the default.
"""

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

Normalisation = Literal["paper", "peak"]
Primitive = Literal["push", "pick", "place"]


def task_progress_reward(weight: float, sub_task_success: bool, progress: float, previous_progress: float,
                         progress_offset: float = 0.0) -> float:
    """The task-progress reward R_tp = W(Phi) X P (eq. 3), a scalar; 0 for an action that reverses progress.

    weight: W(Phi), the weight of the executed primitive (>= 0, unitless).
    sub_task_success: X, whether the primitive succeeded.
    progress: P in [0, 1], the progress towards the overall goal after the action.
    previous_progress: P before the action, in [0, 1]. The paper (section III-C): "actions which reverse the
    progress receive 0 reward", so a successful pick of a cube off the stack being built earns nothing.
    progress_offset: p0 >= 0; P enters eq. 3 as (P + p0) / (1 + p0), still 1 at the goal (0: the paper's P). The
    paper leaves W(Phi) open; with p0 > 0 a successful action keeps a reward when P is still 0 (clutter's first
    pushes, before any block is picked) and the reward varies less within a trial.
    """
    if progress_offset < 0.0:
        raise ValueError(f"progress_offset must be >= 0, got {progress_offset}")
    if weight < 0.0:
        raise ValueError(f"weight must be >= 0, got {weight}")
    for name, value in (("progress", progress), ("previous progress", previous_progress)):
        if not 0.0 <= value <= 1.0:
            raise ValueError(f"{name} must be in [0, 1], got {value}")
    if progress < previous_progress:  # progress reversal
        return 0.0
    return weight * float(sub_task_success) * (progress + progress_offset) / (1.0 + progress_offset)  # eq. 3


def anisotropic_gaussian(
    shape: tuple[int, int],
    center: tuple[int, int],
    theta: float,
    sigma_x_px: float,
    sigma_y_px: float,
    normalisation: Normalisation = "peak",
) -> np.ndarray:
    """The anisotropic Gaussian G (eq. 4) sampled on a map, its x axis along the gripper's x axis at theta.

    shape: (H, W) of the map, in pixels. center: (i, j), the (row, column) of the Gaussian's centre.
    theta: the gripper rotation in radians, counter-clockwise from +x (columns) towards +y (rows).
    sigma_x_px, sigma_y_px: standard deviations along the gripper's x and y axes, in pixels.
    normalisation: "paper" multiplies by 1 / (2 pi sigma_x sigma_y) exactly as eq. 4; "peak" makes
    G(center) = 1.
    Returns an (H, W) float32 array.
    """
    if sigma_x_px <= 0.0 or sigma_y_px <= 0.0:
        raise ValueError(f"sigmas must be > 0 px, got ({sigma_x_px}, {sigma_y_px})")
    if normalisation == "paper":
        scale = 1.0 / (2.0 * math.pi * sigma_x_px * sigma_y_px)
    elif normalisation == "peak":
        scale = 1.0
    else:
        raise ValueError(f"normalisation must be 'paper' or 'peak', got {normalisation!r}")
    d_row = np.arange(shape[0], dtype=np.float64)[:, None] - center[0]
    d_col = np.arange(shape[1], dtype=np.float64)[None, :] - center[1]
    cos_t, sin_t = math.cos(theta), math.sin(theta)
    along = d_col * cos_t + d_row * sin_t  # coordinate along the gripper's x axis
    across = -d_col * sin_t + d_row * cos_t  # coordinate along the gripper's y axis
    exponent = along**2 / (2.0 * sigma_x_px**2) + across**2 / (2.0 * sigma_y_px**2)
    return (scale * np.exp(-exponent)).astype(np.float32)  # eq. 4


def gaussian_smoothed_reward(
    spike: float,
    shape: tuple[int, int],
    center: tuple[int, int],
    theta: float,
    sigma_x_px: float,
    sigma_y_px: float,
    normalisation: Normalisation = "peak",
) -> np.ndarray:
    """The smoothed reward R_g = R_tp (*) G (eq. 5), an (H, W) float32 map.

    R_tp as a map is `spike` at the executed pixel `center` = (i, j) and 0 elsewhere. The convolution of a
    single spike with G is exactly `spike` times G centred on that pixel (G is symmetric, and is evaluated
    analytically, so nothing is lost at the map's borders), so that is how it is computed here: one
    vectorised evaluation of G, no convolution and no pixel loop. Units and shapes as in
    `anisotropic_gaussian`.
    """
    return np.float32(spike) * anisotropic_gaussian(
        shape, center, theta, sigma_x_px, sigma_y_px, normalisation
    )  # eq. 5


def tpg_reward_map(
    spike: float,
    shape: tuple[int, int],
    center: tuple[int, int],
    theta: float,
    sigma_x_px: float,
    sigma_y_px: float,
    normalisation: Normalisation = "peak",
) -> np.ndarray:
    """The task-progress-based Gaussian reward R_tpg = max(R_tp, R_g) (eq. 6), an (H, W) float32 map.

    spike: the reward at the executed pixel (>= 0): R_tp of eq. 3, or the expected-reward label of eq. 2
    when the trainer spreads that instead. center: the executed pixel (i, j); theta: its rotation (radians).
    Sigmas in pixels; see `gaussian_smoothed_reward` and the module docstring for the normalisation.
    """
    if spike < 0.0:
        raise ValueError(f"the reward spike must be >= 0, got {spike}")
    if not (0 <= center[0] < shape[0] and 0 <= center[1] < shape[1]):
        raise ValueError(f"the executed pixel {center} is outside a map of shape {shape}")
    smoothed = gaussian_smoothed_reward(spike, shape, center, theta, sigma_x_px, sigma_y_px, normalisation)
    spike_map = np.zeros(shape, dtype=np.float32)
    spike_map[center[0], center[1]] = spike
    return np.maximum(spike_map, smoothed)  # eq. 6


def expected_reward(reward: float, next_max_q: float, gamma: float) -> float:
    """The expected reward E(s_{t+1}, a_t) = R(s_{t+1}, a_t) + eta gamma R(s_{t+2}, a_{t+1}) (eq. 2), a scalar
    in reward units.

    eta = 1 if reward > 0 else 0, so future reward only flows across successful sub-tasks. The recursion is
    realised by one-step bootstrapping, as in VPG and RoManNet: the future term R(s_{t+2}, a_{t+1}) is
    estimated by `next_max_q`, the network's greedy (maximum) Q value at the next state s_{t+1}.

    reward: the immediate reward R(s_{t+1}, a_t) (e.g. R_tp of eq. 3). gamma: the discount, in [0, 1].
    """
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"gamma must be in [0, 1], got {gamma}")
    eta = 1.0 if reward > 0.0 else 0.0
    return reward + eta * gamma * next_max_q  # eq. 2


def baseline_reward(sub_task_success: bool) -> float:
    """The ablation's reward R_base = X: 1 if the primitive succeeded, else 0."""
    return float(sub_task_success)


def metres_to_pixels(length_m: float, resolution_m_per_px: float) -> float:
    """A length in metres as a (fractional) number of map pixels of `resolution_m_per_px` metres each."""
    if resolution_m_per_px <= 0.0:
        raise ValueError(f"resolution must be > 0 m/px, got {resolution_m_per_px}")
    return length_m / resolution_m_per_px


@dataclass(frozen=True)
class TPGConfig:
    """Settings of the TPG reward (eq. 3-6).

    push_weight, pick_weight, place_weight: W(Phi) of eq. 3 (RoManNet's public code: 0.5, 1.0, 1.0).
    sigma_y_m: the Gaussian's standard deviation across the gripper, in metres.
    anisotropy: sigma_x / sigma_y (the paper: 2), so sigma_x runs along the gripper's x axis.
    normalisation: "peak" (default, G(centre) = 1) or "paper" (eq. 4's 1 / (2 pi sigma_x sigma_y)).
    progress_offset: p0 of `task_progress_reward` (default 0: the paper's P).
    """

    push_weight: float = 0.5
    pick_weight: float = 1.0
    place_weight: float = 1.0
    sigma_y_m: float = 0.01
    anisotropy: float = 2.0
    normalisation: Normalisation = "peak"
    progress_offset: float = 0.0

    def __post_init__(self) -> None:
        if self.progress_offset < 0.0:
            raise ValueError(f"progress_offset must be >= 0, got {self.progress_offset}")
        if min(self.push_weight, self.pick_weight, self.place_weight) < 0.0:
            raise ValueError("TPG weights must be >= 0")
        if self.sigma_y_m <= 0.0 or self.anisotropy <= 0.0:
            raise ValueError("sigma_y_m and anisotropy must be > 0")
        if self.normalisation not in ("paper", "peak"):
            raise ValueError(f"normalisation must be 'paper' or 'peak', got {self.normalisation!r}")

    @property
    def sigma_x_m(self) -> float:
        """The standard deviation along the gripper, in metres: anisotropy x sigma_y_m."""
        return self.anisotropy * self.sigma_y_m

    def weight(self, primitive: Primitive) -> float:
        """W(Phi) of eq. 3 for a primitive ("push", "pick" or "place")."""
        weights = {"push": self.push_weight, "pick": self.pick_weight, "place": self.place_weight}
        if primitive not in weights:
            raise ValueError(f"unknown primitive {primitive!r}")
        return weights[primitive]

    def sigmas_px(self, resolution_m_per_px: float) -> tuple[float, float]:
        """(sigma_x, sigma_y) in pixels of a map of `resolution_m_per_px` metres per pixel."""
        return (
            metres_to_pixels(self.sigma_x_m, resolution_m_per_px),
            metres_to_pixels(self.sigma_y_m, resolution_m_per_px),
        )
