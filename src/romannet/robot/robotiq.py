"""A Robotiq-style 2-finger gripper through the Robotiq URCap's socket on the UR controller (port 63352): one text
command a line, ``SET NAME VALUE ...`` answered ``ack``, ``GET NAME`` answered ``NAME VALUE``. Positions, speeds
and forces are 0..255 (0 open, 255 closed); ``OBJ`` reports the motion's end: 0 moving, 1 or 2 stopped on an object
while opening or closing, 3 at the requested position.
"""

from __future__ import annotations

import socket
import time
from collections.abc import Callable

from romannet.errors import RomannetError
from romannet.files import one_line
from romannet.robot.arm import ArmStopped

_ACTIVATED = 3  # STA once the gripper has activated
_CAUGHT_CLOSING = 2  # OBJ: the fingers stopped on an object while closing
_POLL = 0.01  # s between two status reads


class RobotiqGripper:
    """The gripper at ``host``:``port``; ``speed`` and ``force`` 0..255; every wait gives up after ``timeout`` s."""

    def __init__(self, host: str, port: int, speed: int, force: int, timeout: float = 5.0) -> None:
        self.where, self.timeout = f"{host}:{port}", timeout
        try:
            self.socket = socket.create_connection((host, port), timeout=timeout)
        except OSError as exc:
            raise RomannetError(f"cannot reach the gripper's URCap socket at {self.where} ({one_line(exc)}): is the "
                                "Robotiq URCap installed and the gripper connected?") from None
        self._reader = self.socket.makefile("r", encoding="ascii", newline="\n")
        self._set(ACT=1)
        self._wait("activation", lambda: self._get("STA") == _ACTIVATED)
        self._set(SPE=speed, FOR=force)

    def close_jaws(self) -> None:
        self._move(255)

    def open_jaws(self) -> None:
        self._move(0)

    def holding(self) -> bool:
        """Whether the fingers stopped on an object as they closed."""
        return self._get("OBJ") == _CAUGHT_CLOSING

    def disconnect(self) -> None:
        self._reader.close()
        self.socket.close()

    def _move(self, position: int) -> None:
        self._set(POS=position, GTO=1)
        self._wait(f"the request of position {position}", lambda: self._get("PRE") == position)
        self._wait(f"the motion to position {position}", lambda: self._get("OBJ") != 0)

    def _wait(self, what: str, done: Callable[[], bool]) -> None:
        deadline = time.monotonic() + self.timeout
        while not done():
            if time.monotonic() > deadline:
                raise ArmStopped(f"the gripper at {self.where} did not finish {what} within {self.timeout} s")
            time.sleep(_POLL)

    def _set(self, **values: int) -> None:
        reply = self._ask("SET " + " ".join(f"{name} {value}" for name, value in values.items()))
        if reply != "ack":
            raise ArmStopped(f"the gripper at {self.where} refused {values} (it answered {reply!r})")

    def _get(self, name: str) -> int:
        reply = self._ask(f"GET {name}")
        key, _, value = reply.partition(" ")
        if key != name or not value.strip().isdigit():
            raise ArmStopped(f"the gripper at {self.where} answered {reply!r} to GET {name}")
        return int(value)

    def _ask(self, command: str) -> str:
        try:
            self.socket.sendall((command + "\n").encode("ascii"))
            reply = self._reader.readline()
        except OSError as exc:
            raise ArmStopped(f"lost the connection to the gripper at {self.where} ({one_line(exc)})") from None
        if not reply:
            raise ArmStopped(f"lost the connection to the gripper at {self.where} (it closed the socket)")
        return reply.strip()
