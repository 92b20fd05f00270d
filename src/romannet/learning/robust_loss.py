"""Barron's general robust loss (CVPR 2019): it trains the Q maps, and its value feeds LAE (eq. 7).

rho(x, alpha, c) = |alpha - 2| / alpha * (((x / c)^2 / |alpha - 2| + 1)^(alpha / 2) - 1)

alpha is the shape (2: L2 / 2; 1: pseudo-Huber; 0: Cauchy / Lorentzian; -2: Geman-McClure; -inf: Welsch;
+inf: the exponential limit) and c > 0 the scale, in the units of x, below which the loss is quadratic.
The formula is 0 / 0 at alpha = 0 and alpha = 2 and undefined at +-inf; those four use their exact limits.
Elsewhere it is computed as |alpha - 2| / alpha * expm1(alpha / 2 * log1p((x / c)^2 / |alpha - 2|)), which
is accurate for alpha close to 0 and 2 and keeps the gradient finite (zero) at x = 0.
"""

import math

import torch
from torch import Tensor

from romannet.devices import to_device


def general_robust_loss(x: Tensor, alpha: float, scale: float) -> Tensor:
    """Barron's rho(x, alpha, c), elementwise: a tensor of x's shape (unitless, as x / c is).

    x: residuals, any shape. alpha: the shape parameter, any float including +-inf (not NaN).
    scale: c > 0, in the units of x.
    """
    if math.isnan(alpha):
        raise ValueError("alpha must not be NaN")
    if not scale > 0.0:
        raise ValueError(f"scale must be > 0, got {scale}")
    squared = (x / scale) ** 2
    if alpha == 2.0:
        return 0.5 * squared
    if alpha == 0.0:
        return torch.log1p(0.5 * squared)
    if alpha == -math.inf:
        return -torch.expm1(-0.5 * squared)
    if alpha == math.inf:
        return torch.expm1(0.5 * squared)
    b = abs(alpha - 2.0)
    return (b / alpha) * torch.expm1(0.5 * alpha * torch.log1p(squared / b))


def masked_mean_robust_loss(pred: Tensor, label: Tensor, mask: Tensor, alpha: float, scale: float) -> Tensor:
    """The mean of rho(pred - label, alpha, scale) over the labelled cells (mask True), a scalar tensor on pred's
    device.

    pred, label: the predicted and target Q maps, same shape (e.g. (B, H, W)). mask: a boolean tensor of
    that shape, True where a label exists; at least one cell must be True. The cells are chosen where the mask
    is: a mask and label on the host (a learning step's) keep the device from waiting, and only the labelled
    cells' labels move to pred's device.
    """
    if pred.shape != label.shape or pred.shape != mask.shape:
        raise ValueError(f"shapes differ: pred {pred.shape}, label {label.shape}, mask {mask.shape}")
    if mask.dtype != torch.bool:
        raise ValueError(f"mask must be boolean, got {mask.dtype}")
    cells = torch.nonzero(mask.reshape(-1)).reshape(-1)  # in row-major order, as pred[mask] takes them
    if cells.numel() == 0:
        raise ValueError("the mask selects no cell")
    target = to_device(label.reshape(-1)[cells], pred.device)
    return general_robust_loss(pred.reshape(-1)[to_device(cells, pred.device)] - target, alpha, scale).mean()
