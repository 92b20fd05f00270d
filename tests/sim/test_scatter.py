from dataclasses import replace

import numpy as np
import pybullet
import pytest

from romannet.errors import RomannetError
from romannet.sim.config import RAVENS_WORKBENCH
from romannet.sim.workbench import Workbench


def test_scattered_cubes_rest_apart_on_the_table(cpu_sim):
    bench = Workbench(cpu_sim)
    bench.reset(7)
    cubes = bench.scatter(10, "cube")
    centres = np.array([bench.scene.pose(cube)[0] for cube in cubes])
    gaps = np.linalg.norm(centres[:, None, :2] - centres[None, :, :2], axis=-1)[np.triu_indices(10, 1)]
    assert gaps.min() >= np.hypot(0.05, 0.05)
    np.testing.assert_allclose(centres[:, 2], 0.025, atol=1e-3)  # upright, on the table
    assert bench.scene.is_still()
    assert bench.stack_height().blocks == 1
    assert len(bench.objects_in_workspace()) == 10
    bench.close()


def test_scatter_is_repeatable_and_refuses_what_does_not_fit(cpu_sim):
    bench = Workbench(cpu_sim)
    poses = []
    for _ in range(2):
        bench.reset(3)
        poses.append([bench.scene.pose(cube)[0] for cube in bench.scatter(4, "cube")])
    np.testing.assert_array_equal(poses[0], poses[1])
    bench.reset(3)
    with pytest.raises(RomannetError, match="do not fit"):
        bench.scatter(60, "cube")
    bench.close()


def test_more_clutter_than_the_workspace_holds_is_refused_before_any_drop(cpu_sim):
    from romannet.sim.workbench import clutter_capacity

    with Workbench(cpu_sim) as bench:
        capacity = clutter_capacity(bench.config.workspace)
        with pytest.raises(RomannetError, match=f"the number of blocks to drop = {capacity + 1}: the workspace holds"):
            bench.drop_random(capacity + 1)
        assert bench.objects_in_workspace() == []


def test_a_block_spinning_in_place_is_still_only_where_spin_is_not_checked(cpu_sim):
    assert cpu_sim.physics.check_spin and not RAVENS_WORKBENCH.physics.check_spin
    for check_spin in (True, False):
        config = replace(cpu_sim, physics=replace(cpu_sim.physics, check_spin=check_spin))
        with Workbench(config) as bench:
            bench.reset(7)
            (cube,) = bench.scatter(1, "cube")
            assert bench.scene.is_still()
            pybullet.resetBaseVelocity(cube.body, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0),
                                       physicsClientId=bench.scene.client)  # 1 rad/s about z, not moving
            assert bench.scene.is_still() is not check_spin
            pybullet.resetBaseVelocity(cube.body, (0.01, 0.0, 0.0), (0.0, 0.0, 0.0),
                                       physicsClientId=bench.scene.client)
            assert not bench.scene.is_still(), "moving at 1 cm/s is never still"
