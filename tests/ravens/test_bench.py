import math

import numpy as np
import pytest

from romannet.errors import RomannetError
from romannet.ravens.bench import Grid, RavensBench, fuse
from romannet.ravens.bodies import COLORS, box
from romannet.ravens.config import RavensConfig


def test_the_default_grid_is_ravens_320_by_160_and_cells_round_trip():
    grid = Grid(0.003125)
    assert grid.shape == (320, 160)
    assert grid.cell_center(0, 0) == pytest.approx((0.25 + 0.0015625, -0.5 + 0.0015625))
    for i, j in [(0, 0), (319, 159), (100, 37)]:
        assert grid.cell_of(*grid.cell_center(i, j)) == (i, j)
    assert grid.cell_of(10.0, -10.0) == (0, 159)  # clamped to the map


def test_a_resolution_that_does_not_divide_the_workspace_is_refused():
    with pytest.raises(ValueError, match="does not divide"):
        RavensConfig(resolution=0.003)


def test_fusion_keeps_the_highest_point_and_averages_the_colours_of_the_views_that_see_a_cell():
    grid = Grid(0.25)  # 4 rows x 2 columns
    cell = grid.cell_center(1, 0)
    a = np.array([[*cell, 0.02], [*grid.cell_center(3, 1), 0.05]], np.float32)
    b = np.array([[*cell, 0.04]], np.float32)
    color, height = fuse([a, b], [np.array([[200, 0, 0], [0, 0, 90]], np.uint8), np.array([[0, 100, 0]], np.uint8)],
                         grid, max_height=0.28)
    assert height[1, 0] == pytest.approx(0.04) and height[3, 1] == pytest.approx(0.05)
    assert color[1, 0].tolist() == [100, 50, 0]  # both views saw the cell: the mean of their colours
    assert color[3, 1].tolist() == [0, 0, 90] and height[0, 0] == 0 and color[0, 0].tolist() == [0, 0, 0]


def test_a_box_shows_in_the_fused_height_map_at_its_height(small_ravens):
    with RavensBench(small_ravens) as bench:
        bench.add(box("b", (0.06, 0.06, 0.04), COLORS["red"]), (0.5, 0.1, 0.02))
        bench.settle()
        height = bench.observe().height
        i, j = bench.grid.cell_of(0.5, 0.1)
        assert height[i, j] == pytest.approx(0.04, abs=0.003)
        assert height[bench.grid.cell_of(0.5, -0.2)] == pytest.approx(0.0, abs=0.002)
        assert (height > 0.02).sum() * 0.00625**2 == pytest.approx(0.06 * 0.06, rel=0.35)


def test_pick_place_carries_a_box_turned_by_theta_and_a_pick_on_nothing_moves_nothing(small_ravens):
    with RavensBench(small_ravens) as bench:
        block = bench.add(box("b", (0.04, 0.04, 0.04), COLORS["red"]), (0.4, -0.2, 0.02), 0.0)
        bench.settle()
        outcome = bench.pick_place((0.4, -0.2), (0.6, 0.25), math.radians(30))
        position, yaw = bench.pose(block)
        assert outcome.picked is block
        assert position[:2] == pytest.approx((0.6, 0.25), abs=0.004) and position[2] == pytest.approx(0.02, abs=0.003)
        assert math.degrees(yaw) == pytest.approx(30, abs=2)
        assert bench.pick_place((0.3, 0.4), (0.5, 0.0), 0.0).picked is None
        assert bench.pose(block)[0][:2] == pytest.approx((0.6, 0.25), abs=0.004)
        with pytest.raises(RomannetError, match="outside the workspace"):
            bench.pick_place((0.1, 0.0), (0.5, 0.0), 0.0)
        with pytest.raises(RomannetError, match="spatula"):
            bench.sweep((0.4, 0.0), (0.5, 0.0))


def test_the_spatula_pushes_what_lies_in_its_way(small_ravens):
    with RavensBench(small_ravens, tool="spatula") as bench:
        cube = bench.add(box("c", (0.01,) * 3, COLORS["brown"], mass=0.01), (0.4, 0.0, 0.005))
        bench.settle()
        bench.sweep((0.35, 0.0), (0.55, 0.0))
        assert bench.pose(cube)[0][0] == pytest.approx(0.56, abs=0.02)


def test_restore_returns_the_scene_and_the_map_to_the_snapshot(small_ravens):
    with RavensBench(small_ravens) as bench:
        block = bench.add(box("b", (0.04, 0.04, 0.04), COLORS["red"]), (0.4, -0.2, 0.02))
        bench.settle()
        before = bench.observe().height.copy()
        snapshot = bench.snapshot()
        bench.pick_place((0.4, -0.2), (0.6, 0.2), 0.0)
        bench.restore(snapshot)
        assert bench.pose(block)[0][:2] == pytest.approx((0.4, -0.2), abs=1e-6)
        assert np.array_equal(bench.observe().height, before)
