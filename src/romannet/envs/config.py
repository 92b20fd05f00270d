"""Configuration of the environments."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from romannet.typed_config import at_least


@dataclass(frozen=True)
class EnvConfig:
    """The pixel action grid: R rotations, theta_r = r * 2 pi / R (the paper: 18, every 20 degrees)."""

    rotations: int = 18
    #: The pick's R rotations: "full" (the paper: the whole turn, as every primitive) or "half" (r * pi / R: a
    #: parallel-jaw grasp at theta + pi is the grasp at theta, so half a turn at twice the angular resolution for
    #: the same cost; beyond the paper).
    pick_span: Literal["full", "half"] = "full"

    def __post_init__(self) -> None:
        at_least(self, 1, "rotations")
