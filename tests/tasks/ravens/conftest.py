"""A Ravens workbench (the CPU preset's) for the task tests."""

from __future__ import annotations

import pytest

from romannet.sim.workbench import Workbench


@pytest.fixture
def bench(ravens_sim):
    with Workbench(ravens_sim, seed=0) as workbench:
        yield workbench
