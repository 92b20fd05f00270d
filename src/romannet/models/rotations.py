"""The rotated views every network of romannet scores its rotations on: rotation index r of R is the yaw
``theta_r = r * 2 pi / R``, counter-clockwise from +x (+column) towards +y (+row); ``rotate_maps`` turns a map so
that direction theta_r lands on +column, ``unrotate_maps`` turns it back (see ``romannet.models.pac_romannet`` for
the frames). Shared by PAC-RoManNet's rotated inputs and the transports' turned query windows.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor

from romannet.devices import to_device

__all__ = ["rotate_maps", "rotation_angles", "rotation_padding", "unrotate_maps"]


def rotation_angles(rotations: int) -> Tensor:
    """Gripper yaws ``theta_r = r * 2 pi / R`` in radians, float64 tensor of shape (R,)."""
    if rotations < 1:
        raise ValueError(f"rotations must be >= 1, got {rotations}")
    return torch.arange(rotations, dtype=torch.float64) * (2.0 * math.pi / rotations)


def rotation_padding(height: int, width: int) -> int:
    """Side S of the square a (height x width) map is zero-padded to before rotating.

    The diagonal ``ceil(sqrt(H^2 + W^2))`` rounded up to a multiple of 4 (the GR-ConvNet stride): a square map
    of side n gets at least ``ceil(n * sqrt(2))``; 224 -> 320.
    """
    diag = math.ceil(math.sqrt(height * height + width * width) - 1e-9)
    return 4 * math.ceil(diag / 4)


def _rotation_grid(angles: Tensor, size: tuple[int, int, int, int], inverse: bool) -> Tensor:
    """Sampling grid for ``grid_sample`` that rotates each (H, W) image about its centre by its angle.

    The forward grid samples the input at ``R(theta) p`` for output pixel offset ``p`` (pixels, relative to
    the centre, in (column, row) order), so content at direction theta lands on +column; ``inverse`` uses
    ``R(-theta)``. Normalised coordinates scale columns by 2/W and rows by 2/H, hence the aspect factors.
    """
    n, _, h, w = size
    a = angles.to(torch.float64).reshape(-1)
    if a.numel() == 1 and n > 1:
        a = a.expand(n)
    if a.numel() != n:
        raise ValueError(f"need one angle per batch element: {a.numel()} angles for a batch of {n}")
    c, s = torch.cos(a), torch.sin(a)
    if inverse:
        s = -s
    theta = torch.zeros(n, 2, 3, dtype=torch.float64)
    theta[:, 0, 0] = c
    theta[:, 0, 1] = -s * (h / w)
    theta[:, 1, 0] = s * (w / h)
    theta[:, 1, 1] = c
    return theta


def _sample(x: Tensor, angles: Tensor, inverse: bool, mode: str) -> Tensor:
    if x.dim() != 4:
        raise ValueError(f"expected (N, C, H, W), got {tuple(x.shape)}")
    if not torch.is_tensor(angles):
        angles = torch.as_tensor(angles, dtype=torch.float64)
    theta = _rotation_grid(angles.detach().cpu(), tuple(x.shape), inverse)
    grid = F.affine_grid(to_device(theta, x.device).to(x.dtype), list(x.shape), align_corners=False)
    return F.grid_sample(x, grid, mode=mode, padding_mode="zeros", align_corners=False)


def rotate_maps(x: Tensor, angles: Tensor | Sequence[float] | float, mode: str = "bilinear") -> Tensor:
    """Rotate maps into the canonical view: content at direction ``angles[n]`` from the centre lands on +x.

    Args:
        x: (N, C, H, W) float maps in the map frame (columns +x, rows +y).
        angles: (N,) radians, one per batch element (a single angle is broadcast).
        mode: ``grid_sample`` interpolation, ``"bilinear"`` or ``"nearest"``.

    Returns:
        (N, C, H, W): ``out[p] = x[R(theta) p]`` about the image centre, zeros where the source falls outside.
        No padding is added: pad first (see ``rotation_padding``) to keep the corners.
    """
    return _sample(x, torch.as_tensor(angles, dtype=torch.float64), inverse=False, mode=mode)


def unrotate_maps(y: Tensor, angles: Tensor | Sequence[float] | float, mode: str = "bilinear") -> Tensor:
    """Inverse of ``rotate_maps``: bring canonical-view maps (N, C, H, W) back to the map frame.

    ``out[q] = y[R(-theta) q]``; zeros where the source falls outside.
    """
    return _sample(y, torch.as_tensor(angles, dtype=torch.float64), inverse=True, mode=mode)
