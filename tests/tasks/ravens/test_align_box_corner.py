import math

import pytest

from romannet.sim.actions import ActionGrid
from romannet.tasks.ravens.align_box_corner import BOX_SIZE
from romannet.tasks.ravens.base import planar_pose


def test_a_random_box_and_a_corner_marker_with_four_valid_poses(bench, episode):
    sizes = set()
    for seed in range(4):
        task = episode("align-box-corner", seed)
        assert task.progress(bench) == 0.0
        (box,) = bench.scene.objects
        assert [f.shape.name for f in bench.scene.fixtures] == ["corner"]
        assert all(low <= side <= high for side, (low, high) in zip(box.shape.size, BOX_SIZE, strict=True))
        (goal,) = task.goals
        assert goal.objects == [box] and len(goal.targets) == 4 and goal.reward == 1.0
        first, half_turn, quarter, three_quarters = goal.targets
        assert (half_turn.x, half_turn.y) == pytest.approx((first.x, first.y))
        assert half_turn.yaw - first.yaw == pytest.approx(math.pi)
        x, y, _ = box.shape.size
        assert math.dist((first.x, first.y), (quarter.x, quarter.y)) == pytest.approx(math.sqrt(2) * abs(x - y) / 2)
        assert (quarter.yaw - first.yaw, three_quarters.yaw - first.yaw) == pytest.approx((math.pi / 2, 1.5 * math.pi))
        assert task.ideal_actions == 2 and task.max_steps == 3
        sizes.add(box.shape.size)
    assert len(sizes) == 4


def test_any_of_the_four_poses_earns_the_credit_a_near_miss_none(bench, episode, teleport):
    task = episode("align-box-corner", 1)
    (goal,) = task.goals
    (box,) = goal.objects
    height = box.shape.size[2] / 2
    for target in goal.targets:
        teleport(box, target.x + 0.005, target.y, height, target.yaw + math.radians(10))
        assert task.progress(bench) == 1.0
    first, _, quarter, _ = goal.targets
    teleport(box, first.x + 0.015, first.y, height, first.yaw)
    assert task.progress(bench) == 0.0, "1.5 cm off"
    teleport(box, first.x, first.y, height, first.yaw + math.radians(20))
    assert task.progress(bench) == 0.0, "20 degrees off"
    teleport(box, first.x, first.y, height, quarter.yaw)
    assert task.progress(bench) == 0.0, "turned a quarter without the shift: its corner misses the marker's"


def test_the_marker_is_only_drawn(bench, episode, teleport):
    episode("align-box-corner", 0)
    (marker,) = bench.scene.fixtures
    (box,) = bench.scene.objects
    corner = planar_pose(bench, marker)
    x, y, z = box.shape.size
    over = corner.compose(x / 2, y / 2)  # the box's centre on the marker's corner: it covers both arms
    teleport(box, over.x, over.y, z / 2, corner.yaw)
    bench.scene.settle()
    position, _ = bench.scene.pose(box)
    assert position[2] == pytest.approx(z / 2, abs=4e-4), "on the table, not on the 1 mm marker"


def test_the_marker_arms_are_ravens_and_the_goal_a_half_turn_symmetric(bench, episode):
    task = episode("align-box-corner", 0)
    (marker,) = bench.scene.fixtures
    assert marker.shape.size[:2] == pytest.approx((0.055, 0.055)), "50 mm along each edge and the corner's 5 mm"
    assert task.goals[0].symmetry_of(task.goals[0].objects[0]) == pytest.approx(math.pi)


def test_the_oracle_picks_a_box_and_the_box_turned_half_a_turn_at_the_same_rotation(bench, episode, teleport):
    grid = ActionGrid(18, bench.grid)
    task = episode("align-box-corner", 3)
    (box,) = bench.scene.objects
    pose = planar_pose(bench, box)
    turns = []
    for extra in (0.0, math.pi):
        teleport(box, pose.x, pose.y, box.shape.size[2] / 2, pose.yaw + extra)
        bench.scene.settle()
        turns.append(task.oracle(bench, grid.snap).theta)
    assert turns[0] == pytest.approx(turns[1]) and 0.0 <= turns[0] < math.pi


def test_the_oracle_puts_the_box_in_the_corner(oracle_episode):
    judgements = oracle_episode("align-box-corner", 2)
    assert all(judgement.sub_task_success for judgement in judgements)
    assert judgements[-1].done and judgements[-1].progress == 1.0
