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
