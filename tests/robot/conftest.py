"""The simulated robot at test speeds, and ``ur_rtde``'s three interfaces replaced at their boundary (no controller
exists here)."""

from __future__ import annotations

import sys
import types
from dataclasses import replace

import pytest

from romannet.config import load_config
from romannet.robot.config import ArmConfig, RobotConfig

#: robot.toml of the simulated robot moving at test speeds (the envelope's limits allow them).
FAST_TOML = """
[arm]
speed = 1.0
approach_speed = 0.25
acceleration = 1.0
"""


@pytest.fixture
def robot() -> RobotConfig:
    """The simulated robot's configuration, fast."""
    return replace(RobotConfig(), arm=ArmConfig(speed=1.0, approach_speed=0.25, acceleration=1.0))


@pytest.fixture
def bin_config():
    """The CPU preset's bin picking with 2 items."""
    return load_config("cpu", [("task.name", "bin-picking"), ("task.objects", 2)])


class FakeStatus:
    """ur_rtde's AsyncOperationStatus (the interfaces below keep ur_rtde's camel-case names)."""

    def __init__(self, running: bool) -> None:
        self.running = running

    def isAsyncOperationRunning(self) -> bool:
        return self.running


class FakeController:
    """What the RTDE interfaces would see: the calls made, a tool pose, the safety state; ``stop_at_move`` raises a
    protective stop at that moveL (1 = the first), ``contact_after`` polls of a guarded move find a contact."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []
        self.pose = [0.0, 0.15, 0.4, 3.14159265, 0.0, 0.0]
        self.protective = self.emergency = False
        self.connected = True
        self.vacuum = False
        self.stop_at_move: int | None = None
        self.contact_after = 2
        self.moves = 0
        self._polls = 0

    def moves_sent(self) -> list[tuple]:
        return [call for call in self.calls if call[0] == "moveL"]


def install_fake_ur_rtde(monkeypatch, controller: FakeController) -> None:
    """``rtde_control``, ``rtde_receive`` and ``rtde_io`` modules whose interfaces record into ``controller``."""
    c = controller

    class Control:
        def __init__(self, host: str) -> None:
            c.calls.append(("connect", host))

        def moveL(self, pose, speed, acceleration, asynchronous=False):
            c.moves += 1
            c.calls.append(("moveL", [round(v, 6) for v in pose], speed, acceleration, asynchronous))
            if c.stop_at_move == c.moves:
                c.protective = True
                return False
            c.pose = list(pose)
            c._polls = 0
            return True

        def getAsyncOperationProgressEx(self):
            c._polls += 1
            return FakeStatus(c._polls <= 10)

        def toolContact(self, direction):
            c.calls.append(("toolContact", [round(v, 6) for v in direction]))
            return 1 if c._polls >= c.contact_after else 0

        def stopL(self, deceleration):
            c.calls.append(("stopL", deceleration))

        def setTcp(self, tcp):
            c.calls.append(("setTcp", list(tcp)))

        def isConnected(self):
            return c.connected

        def stopScript(self):
            c.calls.append(("stopScript",))

        def disconnect(self):
            c.calls.append(("disconnect",))

    class Receive:
        def __init__(self, host: str) -> None:
            pass

        def getActualTCPPose(self):
            return list(c.pose)

        def isProtectiveStopped(self):
            return c.protective

        def isEmergencyStopped(self):
            return c.emergency

        def isConnected(self):
            return c.connected

        def getDigitalInState(self, index):
            c.calls.append(("getDigitalInState", index))
            return c.vacuum

        def disconnect(self):
            pass

    class IO:
        def __init__(self, host: str) -> None:
            pass

        def setToolDigitalOut(self, output, level):
            c.calls.append(("setToolDigitalOut", output, level))
            c.vacuum = level
            return True

        def disconnect(self):
            pass

    for name, attribute, cls in (("rtde_control", "RTDEControlInterface", Control),
                                 ("rtde_receive", "RTDEReceiveInterface", Receive),
                                 ("rtde_io", "RTDEIOInterface", IO)):
        module = types.ModuleType(name)
        setattr(module, attribute, cls)
        monkeypatch.setitem(sys.modules, name, module)
