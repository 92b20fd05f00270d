import math

import numpy as np
import pytest

from romannet.errors import RomannetError
from romannet.sim.actions import ActionGrid, PixelAction, WorldAction
from romannet.sim.config import WorkspaceConfig
from romannet.sim.heightmap import MapGrid

GRID = ActionGrid(8, MapGrid(0.007, WorkspaceConfig()))  # 64 x 64 cells of the paper's workspace


def test_a_pixel_action_and_its_array_form_are_one():
    action = PixelAction("place", 3, 20, 41)
    array = action.to_array()
    assert array.dtype == np.int64 and array.tolist() == [2, 3, 20, 41]
    assert np.asarray(action).tolist() == [2, 3, 20, 41]
    assert PixelAction.from_array(array) == action == PixelAction.of(action) == PixelAction.of([2, 3, 20, 41])
    assert action.primitive_index == 2 and action.cell == (3, 20, 41)
    assert isinstance(PixelAction("push", np.int64(1), np.int64(2), np.int64(3)).row, int)


@pytest.mark.parametrize(("made", "message"), [
    (lambda: PixelAction("grasp", 0, 0, 0), "unknown primitive 'grasp'"),
    (lambda: PixelAction.from_array([3, 0, 0, 0]), "primitive index 3 is not in 0..2"),
    (lambda: PixelAction.from_array([-1, 0, 0, 0]), "primitive index -1"),
    (lambda: PixelAction.from_array([1, 0, 0]), "got 3 values"),
])
def test_bad_actions_are_refused_in_one_line(made, message):
    with pytest.raises(RomannetError, match=message) as refused:
        made()
    assert "\n" not in str(refused.value)


def test_the_grid_gives_the_cell_centre_and_the_rotation_angle():
    assert GRID.shape == (64, 64) and GRID.sizes == (3, 8, 64, 64)
    x, y, theta = GRID.pose(PixelAction("pick", 3, 20, 41))
    assert (x, y) == pytest.approx((-0.224 + 41.5 * 0.007, -0.224 + 20.5 * 0.007))
    assert theta == pytest.approx(3 * 2 * math.pi / 8)
    assert GRID.world(PixelAction("pick", 3, 20, 41)) == WorldAction("pick", x, y, theta)


def test_poses_off_the_grid_are_refused():
    with pytest.raises(RomannetError, match="pixel \\(64, 0\\) is outside the 64 x 64 map"):
        GRID.pose(PixelAction("pick", 0, 64, 0))
    with pytest.raises(RomannetError, match="rotation index 8 is not in 0..7"):
        GRID.pose(PixelAction("pick", 8, 0, 0))
    with pytest.raises(RomannetError, match="rotations must be >= 1"):
        ActionGrid(0, GRID.grid)


def test_world_and_pixel_actions_round_trip_and_snap_to_the_grid():
    action = PixelAction("pick", 3, 20, 41)
    assert GRID.nearest(GRID.world(action)) == action
    world = WorldAction("push", 0.3, -0.01, -0.1)  # outside the map in x, just below 0 rad
    nearest = GRID.nearest(world)
    assert nearest.col == 63 and nearest.rotation == 0
    assert GRID.snap(world) == GRID.world(nearest)
    assert GRID.nearest(WorldAction("push", 0.0, 0.0, 2 * math.pi * 7.6 / 8)).rotation == 0  # wraps round


def test_a_half_turn_pick_maps_rotation_r_to_r_pi_over_r_and_back_modulo_pi():
    grid = ActionGrid(8, GRID.grid, ("pick",))
    _, _, theta = grid.pose(PixelAction("pick", 3, 20, 41))
    assert theta == pytest.approx(3 * math.pi / 8)
    assert grid.pose(PixelAction("push", 3, 20, 41))[2] == pytest.approx(3 * 2 * math.pi / 8), "pushes: a whole turn"
    x, y = GRID.grid.cell_center(20, 41)
    assert grid.nearest(WorldAction("pick", x, y, 3 * math.pi / 8 + math.pi)) == PixelAction("pick", 3, 20, 41)
    with pytest.raises(RomannetError, match="unknown primitive 'grasp'"):
        ActionGrid(8, GRID.grid, ("grasp",))
