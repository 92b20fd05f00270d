"""A Ravens workbench (the CPU preset's) for the task tests."""

from __future__ import annotations

import pybullet
import pytest

from romannet.sim.workbench import Workbench
from romannet.tasks import make_task


@pytest.fixture
def bench(ravens_sim):
    with Workbench(ravens_sim, seed=0) as workbench:
        yield workbench


@pytest.fixture
def episode(bench):
    """Start an episode of a Ravens task (by name) on the bench from a seed; returns the task."""

    def start(name, seed):
        task = make_task(name)
        bench.reset(seed)
        task.reset(bench)
        return task

    return start


@pytest.fixture
def teleport(bench):
    """Set an object's pose by hand: its origin at (x, y, z) (m), turned ``yaw`` (rad) about z."""

    def put(obj, x, y, z, yaw=0.0):
        pybullet.resetBasePositionAndOrientation(obj.body, (x, y, z), pybullet.getQuaternionFromEuler((0, 0, yaw)),
                                                 physicsClientId=bench.scene.client)

    return put


@pytest.fixture
def oracle_episode(bench, episode):
    """Play a Ravens task's oracle (the task by name) on the bench from a seed, with exact (not snapped) actions,
    for the task's ideal number of actions; returns each action's judgement."""

    def play(name, seed):
        task = episode(name, seed)
        judgements = []
        for _ in range(task.ideal_actions):
            action = task.oracle(bench, lambda action: action)
            judgements.append(task.judge(bench, getattr(bench, action.primitive)(action.x, action.y, action.theta)))
        return judgements

    return play
