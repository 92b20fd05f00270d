import math

import pytest

from romannet.tasks.ravens.base import planar_pose


def test_an_l_block_and_its_l_fixture(bench, episode):
    task = episode("block-insertion", 0)
    assert task.progress(bench) == 0.0
    (block,) = bench.scene.objects
    (fixture,) = bench.scene.fixtures
    assert (block.shape.name, fixture.shape.name) == ("ell", "ell-fixture")
    assert block.shape.size == (0.08, 0.08, 0.04)
    assert block.shape.volume == pytest.approx(0.08 * 0.03 * 0.04 + 0.05 * 0.03 * 0.04)
    (goal,) = task.goals
    assert goal.objects == [block] and goal.targets == [planar_pose(bench, fixture)] and goal.reward == 1.0
    assert task.ideal_actions == 2 and task.max_steps == 3


def test_the_fixture_walls_are_ravens_thin_and_tall_and_seen(bench, episode):
    task = episode("block-insertion", 0)
    (fixture,) = bench.scene.fixtures
    assert fixture.shape.size[2] == 0.04, "Ravens's fixture.urdf: walls 4 cm tall"
    assert all(min(part.half_extents[:2]) == pytest.approx(0.001) for part in fixture.shape.parts), "2 mm thick"
    target = planar_pose(bench, fixture)
    rim = fixture.shape.size[0] / 2
    # the middle of the wall along the x bar's outer side, in the workspace frame
    x, y = target.x + (rim - 0.001) * math.sin(target.yaw), target.y - (rim - 0.001) * math.cos(target.yaw)
    assert bench.surface_height(x, y) == pytest.approx(0.04, abs=0.003), "the camera sees a 2 mm wall"
    assert task.progress(bench) == 0.0


def test_binary_credit_at_the_fixture_pose_only(bench, episode, teleport):
    task = episode("block-insertion", 1)
    (goal,) = task.goals
    (block,) = goal.objects
    (target,) = goal.targets
    teleport(block, target.x + 0.005, target.y, 0.02, target.yaw + math.radians(10))
    assert task.progress(bench) == 1.0
    teleport(block, target.x + 0.015, target.y, 0.02, target.yaw)
    assert task.progress(bench) == 0.0, "1.5 cm off"
    teleport(block, target.x, target.y, 0.02, target.yaw + math.pi / 2)
    assert task.progress(bench) == 0.0, "an L turned a quarter does not fit"
    teleport(block, target.x, target.y, 0.02, target.yaw + math.pi)
    assert task.progress(bench) == 0.0, "nor half a turn"


def test_the_block_drops_into_the_hole_turned_10_degrees(bench, episode, teleport):
    task = episode("block-insertion", 0)
    (goal,) = task.goals
    (block,) = goal.objects
    (target,) = goal.targets
    teleport(block, target.x, target.y, 0.03, target.yaw + math.radians(10))  # 1 cm above the table, over the hole
    bench.scene.settle()
    position, _ = bench.scene.pose(block)
    assert position[2] == pytest.approx(0.02, abs=1e-3), "on the table inside the walls"
    assert task.progress(bench) == 1.0


def test_the_oracle_inserts_the_block(oracle_episode):
    judgements = oracle_episode("block-insertion", 3)
    assert all(judgement.sub_task_success for judgement in judgements)
    assert judgements[-1].done and judgements[-1].progress == 1.0
