import numpy as np
import pybullet
import pytest

from romannet.sim.heightmap import MapGrid
from romannet.sim.shapes import PALETTE, SHAPE_NAMES, SHAPES
from romannet.sim.workbench import Workbench

SIZES = {
    "triangle": (0.093, 0.05, 0.049),
    "arch": (0.10, 0.05, 0.05),
    "half-cube": (0.05, 0.05, 0.025),
    "plank": (0.10, 0.05, 0.025),
    "cube": (0.05, 0.05, 0.05),
    "long-block": (0.05, 0.05, 0.10),
    "half-cylinder": (0.05, 0.05, 0.025),
    "cylinder": (0.045, 0.045, 0.05),
}
# Fraction of the x-y bounding rectangle the shape covers seen from above.
COVER = {"cylinder": np.pi / 4}


def test_eight_shapes_and_ten_colours():
    assert set(SHAPE_NAMES) == set(SIZES)
    assert len(PALETTE) == 10 and len(set(PALETTE)) == 10


@pytest.mark.parametrize("name", sorted(SIZES))
def test_canonical_size(name):
    points = SHAPES[name].points
    assert tuple(points.max(axis=0) - points.min(axis=0)) == pytest.approx(SIZES[name], abs=1e-4)


@pytest.fixture(scope="module")
def all_shapes_in_view():
    """Each shape alone at the workspace centre, canonical pose, seen by the paper's camera."""
    from romannet.config import load_config

    maps = {}
    with Workbench(load_config("paper").sim) as bench:
        for name in SIZES:
            bench.reset(seed=0)
            obj = bench.scene.spawn(name, (0.0, 0.0, 0.0))
            bench.scene.settle()
            maps[name] = (bench.observe().height.copy(), bench.scene.bounds(obj))
    return maps


@pytest.mark.parametrize("name", sorted(SIZES))
def test_footprint_and_height_on_the_height_map(all_shapes_in_view, name):
    height, (low, _) = all_shapes_in_view[name]
    size_x, size_y, size_z = SIZES[name]
    assert low[2] == pytest.approx(0.0, abs=2e-3), "rests on the table"
    assert height.max() == pytest.approx(size_z, abs=2e-3)
    rows, cols = np.nonzero(height > 0.003)
    resolution = MapGrid(0.002).resolution
    assert (cols.max() - cols.min() + 1) * resolution == pytest.approx(size_x, abs=0.005)
    assert (rows.max() - rows.min() + 1) * resolution == pytest.approx(size_y, abs=0.005)
    area = rows.size * resolution**2
    assert area == pytest.approx(size_x * size_y * COVER.get(name, 1.0), rel=0.12)


def test_triangle_is_a_prism_with_its_ridge_along_y(all_shapes_in_view):
    height, _ = all_shapes_in_view["triangle"]
    grid = MapGrid(0.002)
    centre_row, centre_col = grid.cell_of(0.0, 0.0)
    ridge = height[centre_row, centre_col]
    assert ridge == pytest.approx(0.049, abs=3e-3)
    quarter = height[centre_row, grid.cell_of(0.0232, 0.0)[1]]  # halfway down the slope along x
    assert quarter == pytest.approx(0.049 / 2, abs=4e-3)
    assert np.allclose(height[:, centre_col][height[:, centre_col] > 0.003].max(), ridge, atol=2e-3)


def test_half_cylinder_is_round_across_y_and_flat_along_x(all_shapes_in_view):
    height, _ = all_shapes_in_view["half-cylinder"]
    grid = MapGrid(0.002)
    row, col = grid.cell_of(0.0, 0.0)
    assert height[row, col] == pytest.approx(0.025, abs=2e-3)
    side_row = grid.cell_of(0.0, 0.02)[0]  # 2 cm off the axis: sqrt(0.025^2 - 0.02^2) = 0.015
    assert height[side_row, col] == pytest.approx(0.015, abs=3e-3)
    assert height[row, grid.cell_of(0.02, 0.0)[1]] == pytest.approx(0.025, abs=2e-3)


def test_arch_opening_is_open():
    with Workbench() as bench:
        bench.scene.spawn("arch", (0.0, 0.0, 0.0))
        client = bench.scene.client
        through = pybullet.rayTest((0, -0.2, 0.015), (0, 0.2, 0.015), physicsClientId=client)[0]
        leg = pybullet.rayTest((0.04, -0.2, 0.015), (0.04, 0.2, 0.015), physicsClientId=client)[0]
        top = pybullet.rayTest((0, -0.2, 0.04), (0, 0.2, 0.04), physicsClientId=client)[0]
    assert through[0] == -1, "a ray through the opening hits nothing"
    assert leg[0] != -1 and top[0] != -1


def test_mass_follows_volume():
    assert SHAPES["cube"].mass == pytest.approx(0.05**3 * 600)
    assert SHAPES["half-cylinder"].volume == pytest.approx(np.pi * 0.025**2 / 2 * 0.05, rel=0.01)
    assert SHAPES["arch"].volume == pytest.approx(0.10 * 0.05 * 0.05 - 0.05 * 0.05 * 0.03)
