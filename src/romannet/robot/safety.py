"""The safety envelope: every move is checked before it is sent to the arm. A target outside the configured box of
the base frame, below the floor, above the top, not finite, or a move faster than the speed or acceleration limits
is refused in one line, and nothing moves: a primitive's whole plan is checked before its first move (see
:class:`~romannet.robot.bench.RobotBench`), and each move again as it is sent.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

from romannet.errors import RomannetError
from romannet.robot.arm import Move
from romannet.robot.config import EnvelopeConfig


class UnsafeTarget(RomannetError):
    """A move the safety envelope refuses."""


def check_move(envelope: EnvelopeConfig, move: Move) -> None:
    """Refuse ``move`` (raise :class:`UnsafeTarget`, one line naming the limit) unless it keeps to ``envelope``."""
    pose = move.pose
    if not all(math.isfinite(v) for v in (pose.x, pose.y, pose.z, pose.yaw, move.speed, move.acceleration)):
        raise UnsafeTarget(f"refused: the move to {pose} at yaw {pose.yaw} (speed {move.speed} m/s, acceleration "
                           f"{move.acceleration} m/s^2) is not finite")
    for axis, value, (low, high) in (("x", pose.x, envelope.x), ("y", pose.y, envelope.y)):
        if not low <= value <= high:
            raise UnsafeTarget(f"refused: the target {pose} has {axis} = {value:.3f} m, outside the envelope's "
                               f"{axis} range [{low}, {high}] m")
    if pose.z < envelope.floor:
        raise UnsafeTarget(f"refused: the target {pose} is below the envelope's floor ({envelope.floor} m)")
    if pose.z > envelope.top:
        raise UnsafeTarget(f"refused: the target {pose} is above the envelope's top ({envelope.top} m)")
    if not 0 < move.speed <= envelope.max_speed:
        raise UnsafeTarget(f"refused: the speed {move.speed} m/s of the move to {pose} is not in (0, "
                           f"{envelope.max_speed}] m/s")
    if not 0 < move.acceleration <= envelope.max_acceleration:
        raise UnsafeTarget(f"refused: the acceleration {move.acceleration} m/s^2 of the move to {pose} is not in "
                           f"(0, {envelope.max_acceleration}] m/s^2")


def check_plan(envelope: EnvelopeConfig, moves: Iterable[Move]) -> None:
    """Refuse a plan, before anything moves, if any of its moves leaves ``envelope``."""
    for move in moves:
        check_move(envelope, move)
