import dataclasses
import math

import numpy as np
import pybullet
import pytest

from romannet.errors import RomannetError
from romannet.sim.workbench import Workbench
from romannet.tasks import make_task
from romannet.tasks.ravens.sweeping_piles import CUBES, ZONE_SIZE


@pytest.fixture
def spatula_bench(ravens_sim):
    with Workbench(dataclasses.replace(ravens_sim, gripper="spatula"), seed=0) as workbench:
        yield workbench


def cube_positions(bench, task):
    return np.array([bench.scene.pose(cube)[0] for cube in task.goals[0].objects])


def test_a_pile_of_50_small_cubes_lies_apart_near_the_zone_and_outside_it(spatula_bench):
    task = make_task("sweeping-piles")
    for seed in range(3):
        spatula_bench.reset(seed)
        task.reset(spatula_bench)
        assert task.progress(spatula_bench) == 0.0 and task.primitives == ("push",)
        cubes = task.goals[0].objects
        assert len(cubes) == CUBES and {cube.shape.size for cube in cubes} == {(0.01, 0.01, 0.01)}
        positions = cube_positions(spatula_bench, task)
        gaps = np.linalg.norm(positions[:, None, :2] - positions[None, :, :2], axis=2) + np.eye(CUBES)
        assert gaps.min() > 0.0141, "cubes further apart than their diagonal: none touches another"
        assert np.all(np.abs(positions[:, 2] - 0.005) < 1e-3), "every cube rests on the table"
        centre = np.array([task.zone.x, task.zone.y])
        assert np.linalg.norm(positions[:, :2].mean(axis=0) - centre) <= 0.25 + 0.01
        (zone,) = spatula_bench.scene.fixtures
        assert zone.shape.size[:2] == (ZONE_SIZE, ZONE_SIZE)


def test_the_zone_is_only_drawn_a_cube_on_it_touches_it_not(spatula_bench):
    task = make_task("sweeping-piles")
    task.reset(spatula_bench)
    (zone,) = spatula_bench.scene.fixtures
    client = spatula_bench.scene.client
    cube = task.goals[0].objects[0]
    pybullet.resetBasePositionAndOrientation(cube.body, (task.zone.x, task.zone.y, 0.005), (0, 0, 0, 1),
                                             physicsClientId=client)
    spatula_bench.scene.step(20)
    assert pybullet.getContactPoints(bodyA=zone.body, physicsClientId=client) == ()
    assert spatula_bench.scene.pose(cube)[0][2] == pytest.approx(0.005, abs=5e-4), "on the table, not on the mark"


def test_credit_is_the_fraction_of_the_cubes_inside_the_zone(spatula_bench):
    task = make_task("sweeping-piles")
    spatula_bench.reset(1)
    task.reset(spatula_bench)
    zone, client = task.zone, spatula_bench.scene.client
    cubes = task.goals[0].objects
    for k, cube in enumerate(cubes[:25]):  # 25 cubes well inside, on a 5 x 5 grid about the zone's centre
        where = zone.compose(0.02 * (k % 5 - 2), 0.02 * (k // 5 - 2))
        pybullet.resetBasePositionAndOrientation(cube.body, (where.x, where.y, 0.005), (0, 0, 0, 1),
                                                 physicsClientId=client)
    assert task.progress(spatula_bench) == pytest.approx(0.5)
    edge = zone.compose(ZONE_SIZE / 2, -0.05, 0.0)  # a cube across the edge, half in
    pybullet.resetBasePositionAndOrientation(cubes[25].body, (edge.x, edge.y, 0.005),
                                             pybullet.getQuaternionFromEuler((0, 0, zone.yaw)), physicsClientId=client)
    assert 0.5 < task.progress(spatula_bench) < 0.52


def test_the_task_needs_the_spatula(ravens_sim):
    with Workbench(ravens_sim, seed=0) as suction_bench, pytest.raises(RomannetError, match="spatula"):
        make_task("sweeping-piles").reset(suction_bench)


def test_20_pushes_end_the_episode_and_the_oracle_sweeps_the_pile_into_the_zone(spatula_bench):
    task = make_task("sweeping-piles")
    assert task.out_of_steps(20, 0, False) and not task.out_of_steps(19, 0, False)
    spatula_bench.reset(4)
    task.reset(spatula_bench)
    snap = lambda action: action  # noqa: E731 (the world action as it is)
    for _ in range(task.max_steps):
        action = task.oracle(spatula_bench, snap)
        assert action.primitive == "push" and 0 <= action.theta < 2 * math.pi
        judgement = task.judge(spatula_bench, spatula_bench.push(action.x, action.y, action.theta))
        if judgement.done:
            break
    assert judgement.done and judgement.progress > 0.99
    assert np.all(np.isfinite(cube_positions(spatula_bench, task)))
