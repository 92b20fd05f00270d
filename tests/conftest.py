"""Shared fixtures: small, fast workbench configurations."""

from __future__ import annotations

import pytest

from romannet.config import load_config
from romannet.sim.config import WorkbenchConfig


@pytest.fixture
def cpu_sim() -> WorkbenchConfig:
    """The CPU preset's workbench (320 x 240 camera, 64 x 64 map at 0.007 m)."""
    return load_config("cpu").sim


@pytest.fixture
def fine_sim() -> WorkbenchConfig:
    """The paper's camera and map (640 x 480, 224 x 224 at 0.002 m), for geometry checks."""
    return load_config("paper").sim


@pytest.fixture
def ravens_sim() -> WorkbenchConfig:
    """The Ravens CPU preset's workbench (three 320 x 240 views, a 160 x 80 map at 0.00625 m, suction)."""
    return load_config("ravens-cpu").sim


_HOLD = """
import sys, time
from romannet.files import locked_folder
with locked_folder(sys.argv[1], sys.argv[2]):
    print("held", flush=True)
    time.sleep(120)
"""


@pytest.fixture
def hold_lock():
    """hold(folder, command): a process that holds ``folder``'s lock as ``command`` would, once it says so; killed
    (kill -9) at the end of the test if still alive."""
    import subprocess
    import sys

    holders = []

    def hold(folder, command="romannet train --out held"):
        holder = subprocess.Popen([sys.executable, "-c", _HOLD, str(folder), command], stdout=subprocess.PIPE,
                                  text=True)
        holders.append(holder)
        assert holder.stdout.readline().strip() == "held"
        return holder

    yield hold
    for holder in holders:
        holder.kill()
        holder.wait()
        holder.stdout.close()
