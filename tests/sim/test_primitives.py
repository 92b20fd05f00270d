import dataclasses
import math

import numpy as np
import pybullet
import pytest

from romannet.errors import RomannetError
from romannet.sim.actions import ActionGrid, PixelAction, WorldAction
from romannet.sim.workbench import Workbench


@pytest.fixture
def bench(cpu_sim):
    with Workbench(cpu_sim, seed=0) as workbench:
        yield workbench


def test_pick_an_isolated_cube(bench):
    cube = bench.scene.spawn("cube", (0.05, 0.02, 0.0))
    outcome = bench.pick(0.05, 0.02, 0.3)
    assert outcome.success and outcome.object is cube
    assert bench.held_object() is cube
    assert bench.objects_in_workspace() == []
    assert bench.observe().height.max() < 0.005, "the held block is out of the camera's view"


def test_the_gripper_remembers_the_yaw_a_block_was_picked_at_after_parking_turned_it(cpu_sim):
    with Workbench(dataclasses.replace(cpu_sim, gripper="suction")) as bench:
        cube = bench.scene.spawn("cube", (0.05, 0.02, 0.0), (0.0, 0.0, 1.2))
        bench.pick(0.05, 0.02, 1.0)
        _, relative_yaw = bench.gripper.held_offset()
        _, orientation = bench.scene.pose(cube)
        parked_yaw = pybullet.getEulerFromQuaternion(orientation)[2]
        assert relative_yaw == pytest.approx(0.2, abs=0.02)
        assert parked_yaw == pytest.approx(relative_yaw, abs=0.02), "parked at yaw 0, the block turned back with it"
        assert bench.gripper.gripped_yaw() == pytest.approx(1.2, abs=0.02)
        bench.place(0.0, 0.0, 0.0)
        with pytest.raises(ValueError, match="holds nothing"):
            bench.gripper.gripped_yaw()


def test_pick_on_the_empty_table_fails(bench):
    outcome = bench.pick(0.0, 0.0, 0.0)
    assert not outcome.success and outcome.object is None
    assert "nothing held" in outcome.detail
    assert bench.held_object() is None


def test_pick_beside_a_cube_fails(bench):
    bench.scene.spawn("cube", (0.0, 0.0, 0.0))
    assert not bench.pick(0.12, 0.12, 0.0).success


def test_an_object_wider_than_the_opening_cannot_be_picked(bench):
    bench.scene.spawn("plank", (0.0, 0.0, 0.0))  # 0.10 m along x, 0.05 m along y
    assert not bench.pick(0.0, 0.0, 0.0).success, "jaws closing along x meet 0.10 m > 0.085 m"
    assert bench.pick(0.0, 0.0, math.pi / 2).success, "jaws closing along y grip its 0.05 m width"


def test_push_a_cube_and_detect_the_change(bench):
    cube = bench.scene.spawn("cube", (0.0, 0.0, 0.0))
    outcome = bench.push(-0.06, 0.0, 0.0)  # start beside it, push along +x
    position, _ = bench.scene.pose(cube)
    assert outcome.success and outcome.changed_cells > bench.change_threshold
    assert position[0] > 0.02 and abs(position[1]) < 0.02


def test_push_through_empty_space_changes_nothing(bench):
    bench.scene.spawn("cube", (0.0, 0.0, 0.0))
    outcome = bench.push(-0.15, 0.15, math.pi / 2)
    assert not outcome.success and outcome.changed_cells == 0


def test_place_on_a_cube_raises_the_stack(bench):
    bench.scene.spawn("cube", (0.08, -0.08, 0.0))
    bench.scene.spawn("cube", (-0.08, 0.08, 0.0))
    assert bench.stack_height().blocks == 1
    assert bench.pick(-0.08, 0.08, 0.0).success
    outcome = bench.place(0.08, -0.08, 0.0)
    assert outcome.success
    assert outcome.object_position == pytest.approx((0.08, -0.08, 0.075), abs=0.01)
    stack = bench.stack_height()
    assert stack.blocks == 2 and stack.metres == pytest.approx(0.10, abs=0.005)
    assert bench.held_object() is None


def test_place_on_the_table_keeps_a_stack_of_one(bench):
    bench.scene.spawn("cube", (0.0, 0.0, 0.0))
    assert bench.pick(0.0, 0.0, 0.0).success
    outcome = bench.place(-0.1, -0.1, math.pi / 4)
    assert outcome.success and bench.stack_height().blocks == 1


def test_picking_the_top_block_lowers_the_stack(bench):
    bench.scene.spawn("cube", (0.0, 0.0, 0.0))
    bench.scene.spawn("cube", (0.0, 0.0, 0.05))
    bench.scene.settle()
    assert bench.stack_height().blocks == 2
    assert bench.pick(0.0, 0.0, 0.0).success
    assert bench.stack_height().blocks == 1


def test_refused_actions(bench):
    with pytest.raises(RomannetError, match="holds nothing"):
        bench.place(0.0, 0.0, 0.0)
    with pytest.raises(RomannetError, match="outside the workspace"):
        bench.pick(0.3, 0.0, 0.0)
    with pytest.raises(RomannetError, match="not finite"):
        bench.push(float("nan"), 0.0, 0.0)
    grid = ActionGrid(16, bench.grid)
    with pytest.raises(RomannetError, match="outside the 64 x 64 map"):
        grid.pose(PixelAction("pick", 0, 64, 0))
    with pytest.raises(RomannetError, match="rotation index 16"):
        grid.pose(PixelAction("pick", 16, 0, 0))
    with pytest.raises(RomannetError, match="unknown primitive"):
        bench.act(WorldAction("grasp", 0.0, 0.0, 0.0))
    bench.scene.spawn("cube", (0.0, 0.0, 0.0))
    assert bench.pick(0.0, 0.0, 0.0).success
    with pytest.raises(RomannetError, match="already holds"):
        bench.pick(0.0, 0.0, 0.0)
    with pytest.raises(RomannetError, match="place it first"):
        bench.push(0.0, 0.0, 0.0)


def test_pixel_action_maps_to_the_cell_and_rotation(bench):
    bench.scene.spawn("cube", (0.0, 0.0, 0.0))
    row, col = bench.grid.cell_of(0.0, 0.0)
    grid = ActionGrid(16, bench.grid)
    x, y, theta = grid.pose(PixelAction("pick", 4, row, col))
    assert (x, y) == pytest.approx(bench.grid.cell_center(row, col))
    assert bench.observe().height[row, col] == pytest.approx(0.05, abs=0.002)
    assert theta == pytest.approx(4 * 2 * math.pi / 16)
    assert bench.act(grid.world(PixelAction("pick", 0, row, col))).success


def test_suction_cup_picks_and_places(cpu_sim):
    with Workbench(dataclasses.replace(cpu_sim, gripper="suction")) as bench:
        bench.scene.spawn("cube", (0.05, 0.05, 0.0))
        bench.scene.spawn("cube", (-0.05, -0.05, 0.0))
        assert not bench.pick(0.15, -0.15, 0.0).success
        assert bench.pick(0.05, 0.05, 0.0).success
        assert bench.place(-0.05, -0.05, 0.0).success
        assert bench.stack_height().blocks == 2


def test_same_seed_same_scene_and_outcomes(cpu_sim):
    def run(seed):
        with Workbench(cpu_sim, seed=seed) as bench:
            bench.drop_random(6)
            height = bench.observe().height
            row, col = np.unravel_index(np.argmax(height), height.shape)
            outcome = bench.act(ActionGrid(8, bench.grid).world(PixelAction("pick", 2, int(row), int(col))))
            return height, outcome.success, [o["position"] for o in bench.describe()["objects"]]

    first, second, other = run(5), run(5), run(6)
    assert np.array_equal(first[0], second[0])
    assert first[1] == second[1] and first[2] == second[2]
    assert not np.array_equal(first[0], other[0])
