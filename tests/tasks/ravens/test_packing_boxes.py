import math

import numpy as np
import pytest

from romannet.tasks import make_task
from romannet.tasks.ravens.base import RAVENS_COLORS, planar_pose, yaw_difference
from romannet.tasks.ravens.packing_boxes import INSIDE, kd_split


def test_the_kd_split_tiles_the_inside_with_1_cm_between_pieces():
    rng = np.random.default_rng(0)
    for _ in range(50):
        size = rng.uniform(*INSIDE, size=2)
        pieces = kd_split(tuple(size), rng)
        low = np.array([c - s / 2 for c, s in pieces])
        high = np.array([c + s / 2 for c, s in pieces])
        assert np.all(low >= -size / 2 + 0.01 - 1e-9) and np.all(high <= size / 2 - 0.01 + 1e-9)
        sides = high - low
        assert np.all(sides <= 0.1 + 1e-9) and np.all((sides >= 0.045 - 1e-9) | (sides == (size - 0.02)))
        for i in range(len(pieces)):
            for j in range(i):
                gap = np.maximum(low[i] - high[j], low[j] - high[i])
                assert gap.max() >= 0.01 - 1e-9, "pieces keep 1 cm apart"
        covered = float(np.prod(sides, axis=1).sum())
        assert covered <= float(np.prod(size - 0.02)) + 1e-9


def test_a_container_and_its_boxes_turned_by_multiples_of_20_degrees(bench):
    task = make_task("packing-boxes")
    for seed in range(3):
        bench.reset(seed)
        assert task.reset(bench) == "packing-boxes" and task.progress(bench) == 0.0
        (container,) = bench.scene.fixtures
        (goal,) = task.goals
        assert goal.objects == bench.scene.objects and len(goal.targets) == len(goal.objects)
        inside = (container.shape.size[0] - 0.004, container.shape.size[1] - 0.004)  # Ravens's 2 mm walls
        assert goal.size == pytest.approx(inside) and all(INSIDE[0] <= side <= INSIDE[1] for side in inside)
        assert container.shape.size[2] == 0.05, "Ravens's walls: as tall as the boxes"
        floor = container.shape.parts[0]
        assert floor.half_extents == pytest.approx((inside[0] / 2, inside[1] / 2, 0.001)), "a 2 mm floor"
        assert floor.offset[2] - floor.half_extents[2] == pytest.approx(-0.025), "on the table"
        for box, slot in zip(goal.objects, goal.targets, strict=True):
            turn = yaw_difference(planar_pose(bench, box).yaw, slot.yaw, math.radians(20))
            assert turn == pytest.approx(0.0, abs=1e-4) and box.shape.size[2] == 0.05
        assert task.max_steps == 20


def test_the_camera_sees_the_container_floor_brown_and_2_mm_up(bench, episode):
    episode("packing-boxes", 0)
    (container,) = bench.scene.fixtures
    centre = planar_pose(bench, container)
    assert not any(math.dist((pose.x, pose.y), (centre.x, centre.y)) < 0.03
                   for pose in (planar_pose(bench, box) for box in bench.scene.objects)), "the boxes start outside"
    i, j = bench.grid.cell_of(centre.x, centre.y)
    seen = bench.observe()
    table = float(np.median(seen.height))  # the depth buffer's quantisation lifts the table a little
    assert seen.height[i, j] - table == pytest.approx(0.002, abs=0.001)
    brown = np.array(RAVENS_COLORS["brown"]) * 255
    assert np.abs(seen.color[i, j].astype(float) - brown).max() < 60, "lit brown, not the dark grey workspace"


def test_a_seed_whose_first_layout_has_no_room_for_its_boxes_is_drawn_again_the_same_way(bench):
    task = make_task("packing-boxes")
    layouts, build = [], task.build
    task.build = lambda bench: layouts.append(1) or build(bench)
    poses = []
    for _ in range(2):
        bench.reset(1596)  # its first draw: 14 boxes that do not all fit beside the container
        task.reset(bench)
        assert len(bench.scene.fixtures) == 1 and bench.scene.objects == task.goals[0].objects
        poses.append([(pose.x, pose.y, pose.yaw) for pose in (planar_pose(bench, box) for box in bench.scene.objects)])
    assert len(layouts) == 4 and poses[0] == poses[1]


def test_credit_is_the_fraction_of_the_boxes_inside_the_container(bench, episode, teleport):
    task = episode("packing-boxes", 1)
    (goal,) = task.goals
    assert len(goal.objects) >= 2
    for box, slot in zip(goal.objects, goal.targets, strict=True):
        teleport(box, slot.x, slot.y, 0.025, slot.yaw)
    assert task.progress(bench) == pytest.approx(1.0)
    teleport(goal.objects[0], 0.3, 0.45, 0.025)  # a corner of the workspace, out of the container
    assert 0.0 < task.progress(bench) < 1.0
    points = 64 * len(goal.objects)
    assert task.progress(bench) == pytest.approx((points - 64) / points)


def test_the_oracle_packs_every_box(oracle_episode):
    judgements = oracle_episode("packing-boxes", 0)
    assert all(judgement.sub_task_success for judgement in judgements)
    assert judgements[-1].done and judgements[-1].progress == pytest.approx(1.0)
