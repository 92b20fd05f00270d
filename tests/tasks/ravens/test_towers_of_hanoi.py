import dataclasses
import math

import numpy as np
import pytest

from romannet.sim.actions import ActionGrid
from romannet.sim.grippers import SuctionCup
from romannet.sim.workbench import Outcome, Workbench
from romannet.tasks import make_task
from romannet.tasks.ravens.base import planar_pose
from romannet.tasks.ravens.towers_of_hanoi import BASE_TOP, DISK_RADII, ROD_TOP, hanoi_moves


def test_the_optimal_moves():
    assert hanoi_moves(1, 0, 1, 2) == [(0, 2)]
    assert hanoi_moves(3, 0, 1, 2) == [(0, 2), (1, 1), (0, 1), (2, 2), (0, 0), (1, 2), (0, 2)]


def test_three_disks_stacked_on_the_first_of_three_rods(bench, episode):
    task = episode("towers-of-hanoi", 0)
    assert task.progress(bench) == 0.0
    assert sorted(f.shape.name for f in bench.scene.fixtures) == ["hanoi-base"] * 3 + ["rod"] * 3
    disks = bench.scene.objects
    assert [disk.shape.size[0] / 2 for disk in disks] == pytest.approx(DISK_RADII)
    assert all(disk.shape.size[2] == 0.01 for disk in disks), "Ravens's disk meshes: 10 mm thick"
    first = task.rods[0]
    heights = [bench.scene.pose(disk)[0][2] for disk in disks]
    assert heights[0] > heights[1] > heights[2], "the smallest on top"
    assert heights == pytest.approx([BASE_TOP + 0.025, BASE_TOP + 0.015, BASE_TOP + 0.005], abs=1e-3), "stacked"
    rods = [f for f in bench.scene.fixtures if f.shape.name == "rod"]
    assert all(rod.shape.size[2] == pytest.approx(ROD_TOP - BASE_TOP) == 0.05 for rod in rods), "5 cm above the base"
    hole = min(math.hypot(*part.offset[:2]) - part.half_extents[0] for part in disks[0].shape.parts)
    assert hole == pytest.approx(0.014), "a hole 14 mm across flats: Ravens's 15 mm circle as PyBullet's octagon"
    assert all(math.dist(bench.scene.pose(disk)[0][:2], (first.x, first.y)) < 0.002 for disk in disks)
    assert math.dist((task.rods[0].x, task.rods[0].y), (task.rods[2].x, task.rods[2].y)) == pytest.approx(0.24)
    assert len(task.goals) == 7 and all(goal.reward == pytest.approx(1 / 7) for goal in task.goals)
    assert task.ideal_actions == 14 and task.max_steps == 14


def test_the_camera_tells_the_first_rod_from_the_third(bench, episode):
    """Turned half a turn, a stand of one colour would swap its first and third rods unseen (the module's
    docstring): the base's squares under them must look different in the colour map."""
    task = episode("towers-of-hanoi", 4)
    color = bench.observe().color.astype(float)

    def seen(rod):  # the mean colour of the base's square around ``rod``, outside the largest disk
        around = [rod.compose(dx, dy) for dx in (-0.05, 0.05) for dy in (-0.05, 0.05)]
        return np.mean([color[bench.grid.cell_of(point.x, point.y)] for point in around], axis=0)

    first, second, third = (seen(rod) for rod in task.rods)
    assert np.abs(first - third).max() > 60, "0-255 levels"
    assert np.abs(first - second).max() > 30 and np.abs(second - third).max() > 30


def test_moves_count_in_the_optimal_order_and_stay_counted(bench, episode, teleport):
    task = episode("towers-of-hanoi", 1)
    smallest, middle, largest = bench.scene.objects
    rods = task.rods

    def put(disk, rod, z, dx=0.0):
        teleport(disk, rod.x + dx, rod.y, z)

    def placed():
        return task.judge(bench, Outcome("place", True, "released", 0)).progress

    put(largest, rods[2], 0.02)
    assert placed() == 0.0, "the largest disk's move is the fourth"
    put(largest, rods[0], 0.02)
    put(smallest, rods[2], 0.02, dx=0.007)  # resting against the rod
    assert placed() == pytest.approx(1 / 7)
    put(middle, rods[1], 0.02)
    assert placed() == pytest.approx(2 / 7)
    put(smallest, rods[1], 0.035, dx=-0.012)
    assert placed() == pytest.approx(2 / 7), "1.2 cm off the rod's axis"
    put(smallest, rods[1], 0.035)
    assert placed() == pytest.approx(3 / 7), "the first move stays counted though the smallest disk left rod 3"


def test_picks_keep_the_cup_clear_of_every_rod(bench, episode):
    task = episode("towers-of-hanoi", 0)
    smallest = bench.scene.objects[0]
    centre = planar_pose(bench, smallest)
    cells = task.pick_cells(bench, smallest)
    assert len(cells) > 0
    for i, j in cells:
        x, y = bench.grid.cell_center(i, j)
        assert math.hypot(x - centre.x, y - centre.y) > SuctionCup.radius + 0.005
        assert all(math.hypot(x - rod.x, y - rod.y) > SuctionCup.radius + 0.005 for rod in task.rods)
        assert math.hypot(x - centre.x, y - centre.y) < DISK_RADII[0]
    assert len(task.pick_cells(bench, bench.scene.objects[1])) == 0, "covered by the smallest"


def test_the_oracle_makes_the_optimal_moves(oracle_episode):
    judgements = oracle_episode("towers-of-hanoi", 2)
    assert [judgement.progress for judgement in judgements[1::2]] == pytest.approx([k / 7 for k in range(1, 8)])
    assert judgements[-1].done


def test_the_oracle_puts_each_disk_down_unturned_on_the_action_grid(bench, episode):
    task = episode("towers-of-hanoi", 3)
    grid = ActionGrid(18, bench.grid)
    for _ in range(task.ideal_actions):
        action = task.oracle(bench, grid.snap)
        disk = bench.held_object()  # None before a pick
        before = planar_pose(bench, disk).yaw if action.primitive == "place" else None
        task.judge(bench, getattr(bench, action.primitive)(action.x, action.y, action.theta))
        if before is not None:  # any yaw fits a disk: the grid's rotation is the pick's, not the one of 18 whose
            # cell happens to snap nearest
            assert abs(math.remainder(planar_pose(bench, disk).yaw - before, 2 * math.pi)) < math.radians(5)
    assert task.progress(bench) == pytest.approx(1.0), "every move lands on its rod from the grid's cells"


@pytest.mark.parametrize(("tip_radius", "holds"), [(SuctionCup.radius, False), (0.001, True)])
def test_only_ravens_thin_suction_tip_picks_the_smallest_disk_beside_its_rod(ravens_sim, tip_radius, holds):
    """14 mm from the first rod's axis, on the top disk of the tower: the cup (12 mm radius) comes down on the rod,
    Ravens's 1 mm tip on the disk."""
    with Workbench(dataclasses.replace(ravens_sim, suction_tip_radius=tip_radius), seed=0) as bench:
        task = make_task("towers-of-hanoi")
        task.reset(bench)
        rod = task.rods[0]
        outcome = bench.pick(rod.x + 0.014, rod.y, 0.0)
        assert outcome.success is holds
        assert (bench.held_object() is bench.scene.objects[0]) is holds, "the smallest disk, or nothing"
