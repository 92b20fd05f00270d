"""Shared fixtures: small, fast workbench configurations; the ``cuda`` marker's skips, counted in the summary;
one core's threads for each of pytest-xdist's test processes."""

from __future__ import annotations

import os

import pytest

from romannet.config import load_config
from romannet.sim.config import WorkbenchConfig

#: Why a test marked ``cuda`` is skipped.
NO_CUDA = "needs a CUDA GPU; torch.cuda.is_available() is False here"


def pytest_configure(config: pytest.Config) -> None:
    """Under pytest-xdist (``pytest -n N``), give each test process and what it starts its share of the cores.
    Torch and OpenMP otherwise start a thread per core in every process, N times the cores in all, and the
    processes slow each other down."""
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "0"))
    if workers < 1:
        return
    import torch

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    threads = max(1, cores // workers)
    os.environ["OMP_NUM_THREADS"] = os.environ["MKL_NUM_THREADS"] = str(threads)  # the processes a test starts
    torch.set_num_threads(threads)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Skip the tests marked ``cuda`` where no CUDA GPU is available."""
    import torch

    if torch.cuda.is_available():
        return
    skip = pytest.mark.skip(reason=NO_CUDA)
    for item in items:
        if item.get_closest_marker("cuda") is not None:
            item.add_marker(skip)


def pytest_terminal_summary(terminalreporter, exitstatus: int, config: pytest.Config) -> None:
    """Say how many CUDA tests did not run."""
    skipped = [report for report in terminalreporter.stats.get("skipped", []) if NO_CUDA in str(report.longrepr)]
    if skipped:
        terminalreporter.write_line(f"CUDA tests skipped: {len(skipped)} ({NO_CUDA})")


@pytest.fixture
def no_cuda(monkeypatch):
    """A machine without CUDA: this one, or a GPU machine made to look so."""
    import torch

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)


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
