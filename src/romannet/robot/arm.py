"""The arm commands every arm backend executes (the UR arm, the simulated one): top-down linear moves of the tool
point, grip and release, and whether the tool holds something. The primitives (:mod:`romannet.robot.bench`) and
the calibration are built on these alone, and every move is checked by the safety envelope before it is sent.

Poses are in the robot's base frame: the tool point's position in metres and the yaw theta (radians) of the tool's
x axis (the jaws' closing direction, the push direction), which points along (cos theta, sin theta); the tool axis
points straight down.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from romannet.errors import RomannetError


@dataclass(frozen=True)
class ToolPose:
    """A top-down pose of the tool point: x, y, z metres in the base frame, yaw radians."""

    x: float
    y: float
    z: float
    yaw: float = 0.0

    @property
    def position(self) -> np.ndarray:
        """(3,) metres."""
        return np.array([self.x, self.y, self.z])

    def rotation(self, yaw_offset: float = 0.0) -> np.ndarray:
        """(3, 3): the tool frame in the base frame, turned ``yaw_offset`` further about the tool axis (how the
        tool sits on the flange): a turn of pi about x (the tool axis down), then of the yaw about z."""
        c, s = math.cos(self.yaw + yaw_offset), math.sin(self.yaw + yaw_offset)
        return np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])

    def moved(self, dx: float = 0.0, dy: float = 0.0, z: float | None = None) -> ToolPose:
        """This pose moved by (dx, dy) metres, at height ``z`` (None: its own)."""
        return ToolPose(self.x + dx, self.y + dy, self.z if z is None else z, self.yaw)

    def __str__(self) -> str:
        return f"({self.x:.3f}, {self.y:.3f}, {self.z:.3f}) m"


@dataclass(frozen=True)
class Move:
    """A linear move of the tool point to ``pose`` at ``speed`` m/s and ``acceleration`` m/s^2; a ``guarded`` one
    (a descent) stops where the tool, or what it holds, first touches something."""

    pose: ToolPose
    speed: float
    acceleration: float
    guarded: bool = False


class ArmStopped(RomannetError):
    """The arm stopped: a protective or emergency stop, or the connection to it was lost. The action fails and
    the run stops (a training run with a checkpoint, which ``--resume`` continues)."""


class Arm(Protocol):
    """An arm backend. Each method raises :class:`ArmStopped` when the arm stops."""

    def move(self, move: Move) -> bool:
        """Execute a linear move; returns whether the target was reached (False: a guarded move touched)."""
        ...

    def grip(self) -> None:
        """Open the vacuum valve, or close the jaws."""

    def release(self) -> None:
        """Close the vacuum valve, or open the jaws."""

    def holding(self) -> bool:
        """Whether the tool holds a part: the vacuum sensor, or the gripper's object detection."""
        ...

    def tool_pose(self) -> ToolPose:
        """Where the tool point is now (the controller's measure)."""
        ...

    def close(self) -> None:
        """Release the connection."""
