"""Configuration of the environments."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class EnvConfig:
    """The pixel action grid: R rotations, theta_r = r * 2 pi / R (the paper: 18, every 20 degrees)."""

    rotations: int = 18
