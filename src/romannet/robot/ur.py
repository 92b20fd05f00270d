"""The UR arm backend, on ``ur_rtde``'s three interfaces (RTDE control, receive and I/O), imported when the arm is
opened (``pip install 'romannet[robot]'``).

- A move is ``moveL`` to the tool pose (x, y, z and the rotation vector of the top-down orientation at the pose's
  yaw plus ``arm.yaw_offset``) at the move's speed and acceleration. A guarded move is an asynchronous ``moveL``
  watched with ``toolContact`` along the direction of travel, and ``stopL`` at the first contact.
- After every command the controller's state is read: a protective or emergency stop, a move the controller did
  not finish, a lost connection or an interface that raises ends the action as :class:`ArmStopped`.
- The suction cup: the tool digital output ``tool.suction_output`` opens the vacuum valve; the tool digital input
  ``tool.vacuum_input`` (``ur_rtde``'s input 16 + n) is the vacuum sensor. The parallel gripper: a Robotiq-style
  gripper through its URCap's socket (:mod:`romannet.robot.robotiq`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np
from scipy.spatial.transform import Rotation

from romannet.errors import RomannetError
from romannet.files import one_line
from romannet.robot.arm import ArmStopped, Move, ToolPose
from romannet.robot.config import ArmConfig, ToolConfig
from romannet.robot.robotiq import RobotiqGripper

#: ur_rtde numbers the tool's digital inputs after the 8 standard and 8 configurable ones.
TOOL_INPUT_BASE = 16
STOP_DECELERATION = 2.0  # m/s^2: stopL at a contact
_POLL = 0.002  # s between two reads of a guarded move (the controller's 500 Hz)
_GUARD_MARGIN = 2.0  # s a guarded move may take beyond twice its distance over its speed
T = TypeVar("T")


def import_ur_rtde() -> tuple[Any, Any, Any]:
    """``rtde_control``, ``rtde_receive`` and ``rtde_io``, refused in one line naming the extra."""
    try:
        import rtde_control
        import rtde_io
        import rtde_receive
    except ImportError:
        raise RomannetError("the UR arm needs ur_rtde: pip install 'romannet[robot]'") from None
    return rtde_control, rtde_receive, rtde_io


def ur_pose(pose: ToolPose, yaw_offset: float) -> list[float]:
    """``[x, y, z, rx, ry, rz]``: the tool pose as the controller takes it (metres, a rotation vector)."""
    return [pose.x, pose.y, pose.z, *Rotation.from_matrix(pose.rotation(yaw_offset)).as_rotvec().tolist()]


class URArm:
    """A UR arm at ``arm.host`` with the tool of ``tool``."""

    def __init__(self, arm: ArmConfig, tool: ToolConfig) -> None:
        if not arm.host:
            raise RomannetError("arm.host is not set in robot.toml: the UR controller's address")
        rtde_control, rtde_receive, rtde_io = import_ur_rtde()
        self.arm, self.tool, self.host = arm, tool, arm.host
        try:
            self.control = rtde_control.RTDEControlInterface(arm.host)
            self.receive = rtde_receive.RTDEReceiveInterface(arm.host)
            self.io = rtde_io.RTDEIOInterface(arm.host)
        except RuntimeError as exc:
            raise RomannetError(f"cannot connect to the UR controller at {arm.host}: {one_line(exc)}") from None
        if arm.tcp:
            self._call("setting the TCP", lambda: self.control.setTcp(list(arm.tcp)))
        self.gripper = (RobotiqGripper(arm.host, tool.gripper_port, tool.gripper_speed, tool.gripper_force)
                        if tool.kind == "parallel-jaw" else None)

    def move(self, move: Move) -> bool:
        target, what = ur_pose(move.pose, self.arm.yaw_offset), f"the linear move to {move.pose}"
        if not move.guarded:
            finished = self._call(what, lambda: self.control.moveL(target, move.speed, move.acceleration, False))
            if not finished:
                raise ArmStopped(f"the controller did not finish {what}")
            return True
        start = np.array(self._call(what, self.receive.getActualTCPPose)[:3])
        distance = float(np.linalg.norm(move.pose.position - start))
        direction = [*((move.pose.position - start) / max(distance, 1e-9)).tolist(), 0.0, 0.0, 0.0]
        self._call(what, lambda: self.control.moveL(target, move.speed, move.acceleration, True))
        deadline = time.monotonic() + 2 * distance / move.speed + _GUARD_MARGIN
        while self._call(what, lambda: self.control.getAsyncOperationProgressEx().isAsyncOperationRunning()):
            if self._call(what, lambda: self.control.toolContact(direction)) > 0:
                self._call(what, lambda: self.control.stopL(STOP_DECELERATION))
                return False
            if time.monotonic() > deadline:
                self._call(what, lambda: self.control.stopL(STOP_DECELERATION))
                raise ArmStopped(f"the controller did not finish the guarded {what} in time")
            time.sleep(_POLL)
        return True

    def grip(self) -> None:
        if self.gripper is not None:
            self._call("closing the gripper", self.gripper.close_jaws)
        else:
            self._valve(True)

    def release(self) -> None:
        if self.gripper is not None:
            self._call("opening the gripper", self.gripper.open_jaws)
        else:
            self._valve(False)

    def holding(self) -> bool:
        if self.gripper is not None:
            return self._call("reading the gripper", self.gripper.holding)
        sensor = TOOL_INPUT_BASE + self.tool.vacuum_input
        return bool(self._call("reading the vacuum sensor", lambda: self.receive.getDigitalInState(sensor)))

    def tool_pose(self) -> ToolPose:
        x, y, z, *rotation = self._call("reading the tool's pose", self.receive.getActualTCPPose)
        matrix = Rotation.from_rotvec(rotation).as_matrix()
        return ToolPose(x, y, z, math.atan2(matrix[1, 0], matrix[0, 0]) - self.arm.yaw_offset)

    def close(self) -> None:
        """Stop the control script and disconnect, whatever state the controller is in."""
        for step in (self.control.stopScript, self.control.disconnect, self.receive.disconnect, self.io.disconnect,
                     *(() if self.gripper is None else (self.gripper.disconnect,))):
            try:
                step()
            except (RuntimeError, OSError):
                continue

    def _valve(self, on: bool) -> None:
        self._call("switching the vacuum valve", lambda: self.io.setToolDigitalOut(self.tool.suction_output, on))
        time.sleep(self.tool.settle_time)  # the vacuum builds up or falls before the sensor is read

    def _call(self, what: str, command: Callable[[], T]) -> T:
        """``command()``, then the controller's state: a stop or a lost connection is :class:`ArmStopped`."""
        try:
            result = command()
        except RuntimeError as exc:  # ur_rtde raises RuntimeError when the connection breaks
            raise ArmStopped(f"the controller failed during {what}: {one_line(exc)}") from None
        if not (self.control.isConnected() and self.receive.isConnected()):
            raise ArmStopped(f"lost the connection to the arm at {self.host} during {what}")
        if self.receive.isProtectiveStopped():
            raise ArmStopped(f"protective stop during {what}")
        if self.receive.isEmergencyStopped():
            raise ArmStopped(f"emergency stop during {what}")
        return result
