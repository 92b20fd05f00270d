import numpy as np
import pytest

from romannet.errors import RomannetError
from romannet.sim.config import RAVENS_WORKBENCH, WorkspaceConfig
from romannet.sim.heightmap import (
    MapGrid,
    change_threshold_cells,
    changed_cells,
    depth_to_points,
    fuse_views,
    pixel_rays,
    project_heightmap,
)
from romannet.sim.workbench import Workbench


def test_cell_convention():
    grid = MapGrid(0.002)
    assert grid.shape == (224, 224)
    x, y = grid.cell_center(0, 0)
    assert x == pytest.approx(-0.224 + 0.001) and y == pytest.approx(-0.224 + 0.001)
    x, y = grid.cell_center(10, 3)  # row i runs along y, column j along x
    assert x == pytest.approx(-0.224 + 3.5 * 0.002) and y == pytest.approx(-0.224 + 10.5 * 0.002)
    assert grid.cell_of(x, y) == (10, 3)


def test_resolution_must_divide_the_workspace():
    with pytest.raises(RomannetError, match="does not divide"):
        MapGrid(0.003)


def test_highest_point_wins_and_empty_cells_are_zero():
    grid = MapGrid(0.112)  # 4 x 4 cells
    x, y = grid.cell_center(1, 2)
    points = np.array([[x, y, 0.02], [x, y, 0.07], [x + 0.01, y, 0.05], [5.0, 5.0, 0.3]], np.float32)
    colors = np.array([[10, 10, 10], [200, 0, 0], [0, 200, 0], [0, 0, 200]], np.uint8)
    color_map, height_map = project_heightmap(points, colors, grid, max_height=0.4)
    assert height_map[1, 2] == pytest.approx(0.07)
    assert color_map[1, 2].tolist() == [200, 0, 0]
    assert np.count_nonzero(height_map) == 1  # the point outside the workspace is dropped
    assert color_map[0, 0].tolist() == [0, 0, 0]


def test_heights_are_clipped_to_the_range():
    grid = MapGrid(0.224)
    points = np.array([[-0.1, -0.1, -0.02], [0.1, 0.1, 0.9]], np.float32)
    _, height_map = project_heightmap(points, np.zeros((2, 3), np.uint8), grid, max_height=0.4)
    assert height_map[0, 0] == 0.0 and height_map[1, 1] == pytest.approx(0.4)


def test_back_projection_of_a_flat_image_looking_down():
    camera_to_world = np.eye(4)
    camera_to_world[:3, :3] = np.diag([1.0, -1.0, -1.0])  # x right, y down = -y world, looking down -z
    camera_to_world[:3, 3] = (0, 0, 1.0)
    rays = pixel_rays(6, 4, fx=3.0, fy=3.0, camera_to_world=camera_to_world)
    points = depth_to_points(np.full((4, 6), 1.0, np.float32), rays, camera_to_world[:3, 3])
    assert np.allclose(points[:, 2], 0.0, atol=1e-6)
    # Top-left pixel centre (0.5 - 3) / 3 to the left, (0.5 - 2) / 3 above the optical axis.
    assert points[0, :2] == pytest.approx([-2.5 / 3, 1.5 / 3])


def test_change_detection():
    before = np.zeros((8, 8), np.float32)
    after = before.copy()
    after[:2, :3] = 0.05
    after[7, 7] = 0.005  # below the 1 cm threshold
    after[6, 6] = 0.5  # above 0.3 m: not a push's doing
    assert changed_cells(before, after) == 6
    assert change_threshold_cells(0.002) == 300
    assert change_threshold_cells(0.004) == 75


def test_a_cube_at_a_known_pose_gives_the_right_cells_and_height(fine_sim):
    with Workbench(fine_sim) as bench:
        bench.scene.spawn("cube", (0.05, -0.03, 0.0))
        height = bench.observe().height
    rows, cols = np.nonzero(height > 0.04)
    grid = MapGrid(0.002)
    # The cube spans x 0.025..0.075 and y -0.055..-0.005: cells whose centres lie inside.
    assert (cols.min(), cols.max()) == (grid.cell_of(0.026, 0)[1], grid.cell_of(0.074, 0)[1])
    assert (rows.min(), rows.max()) == (grid.cell_of(0, -0.054)[0], grid.cell_of(0, -0.006)[0])
    assert rows.size == 25 * 25
    assert height.max() == pytest.approx(0.05, abs=0.001)
    assert height[0, 0] == pytest.approx(0.0, abs=0.001)


def test_depth_noise_is_off_by_default_and_seeded_when_on(cpu_sim):
    import dataclasses

    with Workbench(cpu_sim, seed=3) as bench:
        assert np.array_equal(bench.observe().height, np.zeros_like(bench.observe().height))
    noisy = dataclasses.replace(cpu_sim, camera=dataclasses.replace(cpu_sim.camera, depth_noise_std=0.002))
    maps = []
    for _ in range(2):
        with Workbench(noisy, seed=3) as bench:
            maps.append(bench.observe().height)
    assert np.array_equal(maps[0], maps[1])
    assert np.count_nonzero(maps[0]) > 0


def test_the_default_workspace_is_the_papers_square():
    workspace = WorkspaceConfig()
    assert workspace.x == workspace.y == (-0.224, 0.224) and workspace.center == (0.0, 0.0)
    assert MapGrid(0.002).workspace == workspace


def test_a_rectangular_grid_has_rows_along_y_and_columns_along_x():
    grid = MapGrid(0.003125, RAVENS_WORKBENCH.workspace)
    assert grid.shape == (320, 160)
    assert grid.cell_center(0, 0) == pytest.approx((0.25 + 0.0015625, -0.5 + 0.0015625))
    x, y = grid.cell_center(300, 7)
    assert x == pytest.approx(0.25 + 7.5 * 0.003125) and y == pytest.approx(-0.5 + 300.5 * 0.003125)
    assert grid.cell_of(x, y) == (300, 7)
    assert grid.clip(400, -3) == (319, 0)
    assert MapGrid(0.00625, RAVENS_WORKBENCH.workspace).shape == (160, 80)


def test_bad_workspaces_and_resolutions_are_refused_in_one_line():
    with pytest.raises(RomannetError, match=r"workspace x range \[0.5, 0.25\] m is not an increasing"):
        WorkspaceConfig(x=(0.5, 0.25))
    with pytest.raises(RomannetError, match="does not divide the 0.5 m side"):
        MapGrid(0.003, WorkspaceConfig(x=(0.25, 0.75), y=(-0.003, 0.003)))
    with pytest.raises(RomannetError, match="must be positive"):
        MapGrid(0.0)


def test_fused_views_average_colour_where_seen_and_keep_the_highest_point():
    grid = MapGrid(0.112)  # 4 x 4 cells
    a, b = grid.cell_center(0, 0), grid.cell_center(2, 3)
    first = (np.array([[*a, 0.02], [*b, 0.05]], np.float32), np.array([[100, 0, 0], [0, 0, 90]], np.uint8))
    second = (np.array([[*a, 0.06]], np.float32), np.array([[201, 50, 0]], np.uint8))
    color, height = fuse_views([first, second], grid, max_height=0.4)
    assert height[0, 0] == pytest.approx(0.06) and height[2, 3] == pytest.approx(0.05)
    assert color[0, 0].tolist() == [150, 25, 0], "the mean of the two views that see the cell"
    assert color[2, 3].tolist() == [0, 0, 90], "only the first view sees this cell"
    assert color[1, 1].tolist() == [0, 0, 0] and height[1, 1] == 0.0
    single = project_heightmap(*first, grid, max_height=0.4)
    assert all(np.array_equal(x, y) for x, y in zip(single, fuse_views([first], grid, 0.4), strict=True))


def test_the_ravens_views_see_the_whole_workspace(ravens_sim):
    with Workbench(ravens_sim) as bench:
        assert len(bench.cameras) == 3
        color = bench.observe().color
    assert color.shape == (160, 80, 3)
    assert np.count_nonzero(color.sum(axis=-1) == 0) == 0, "every cell of the empty table is seen"
