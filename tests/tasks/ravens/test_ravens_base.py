import math

import numpy as np
import pybullet
import pytest

from romannet.errors import RomannetError
from romannet.sim.workbench import Outcome, Workbench
from romannet.tasks.ravens.base import NoRoom, PoseGoal, RavensTask, Target, ZoneGoal, visible_cells, yaw_difference
from romannet.tasks.ravens.objects import BLOCK


def block_at(bench, x, y, yaw=0.0, z=0.0):
    return bench.scene.spawn(BLOCK, (x, y, z), (0.0, 0.0, yaw))


def test_yaw_difference_is_modulo_the_symmetry():
    assert yaw_difference(math.radians(95), 0.0, math.pi / 2) == pytest.approx(math.radians(5))
    assert yaw_difference(math.radians(80), 0.0, math.pi / 2) == pytest.approx(math.radians(10))
    assert yaw_difference(2.0, 0.1, 0.0) == 0.0, "symmetry 0: any yaw"


def test_pose_goal_credits_each_object_within_1_cm_and_15_degrees_once_per_target(bench):
    targets = [Target(0.4, 0.0, 0.0), Target(0.6, 0.0, 0.0)]
    near = block_at(bench, 0.405, 0.0, math.radians(100))  # 5 mm off, 10 degrees off modulo 90
    twin = block_at(bench, 0.4, 0.06)  # 6 cm from the first target, 0.2 m from the second
    goal = PoseGoal([near, twin], targets, reward=0.5, symmetry=math.pi / 2)
    assert goal.credit(bench) == pytest.approx(0.25)
    assert goal.matching(bench) == {0: 0}
    assert [(obj, target) for obj, target, _ in goal.pending(bench)] == [(twin, targets[1])]
    turned = PoseGoal([near], targets[:1], reward=1.0, symmetry=math.pi / 2, yaw_tolerance=math.radians(5))
    assert turned.credit(bench) == 0.0, "10 degrees off is outside a 5 degree tolerance"
    only_second = PoseGoal([near], targets, reward=1.0, allowed=np.array([[False, True]]))
    assert only_second.credit(bench) == 0.0, "an object counts only at a target it may go to"


def test_one_target_takes_one_object(bench):
    first, second = block_at(bench, 0.4, 0.0), block_at(bench, 0.4, 0.005, z=0.04)  # stacked on the same target
    bench.scene.settle()
    goal = PoseGoal([first, second], [Target(0.4, 0.0)], reward=1.0, symmetry=math.pi / 2)
    assert goal.credit(bench) == pytest.approx(0.5)


def test_zone_goal_credits_the_fraction_of_the_object_inside(bench):
    block = block_at(bench, 0.5, 0.0)
    goal = ZoneGoal([block], [Target(0.5, 0.0)], reward=1.0, zone=Target(0.5, 0.02), size=(0.2, 0.04))
    assert goal.credit(bench) == pytest.approx(0.5), "the zone covers the block's half with y >= 0"
    turned = ZoneGoal([block], [Target(0.5, 0.0)], reward=1.0, zone=Target(0.5, 0.0, math.pi / 2), size=(0.04, 1.0))
    assert turned.credit(bench) == pytest.approx(1.0)


def test_goals_without_objects_or_with_a_bad_allowed_matrix_are_refused(bench):
    with pytest.raises(RomannetError, match="a goal needs objects"):
        PoseGoal([], [Target(0.5, 0.0)], reward=1.0)
    with pytest.raises(RomannetError, match=r"allowed matrix of \(1, 1\)"):
        PoseGoal([block_at(bench, 0.5, 0.0)], [Target(0.5, 0.0)], reward=1.0, allowed=np.ones((2, 1)))


class TwoRows(RavensTask):
    """Two blocks to two places, one after the other, worth 0.6 and 0.4."""

    name = "two-rows"
    max_steps = 3

    def build(self, bench):
        self.blocks = [self.add_object(bench, BLOCK, (1.0, 0.0, 0.0)) for _ in range(2)]
        self.places = [Target(0.4, -0.3), Target(0.6, 0.3)]
        return [PoseGoal([self.blocks[0]], [self.places[0]], 0.6, symmetry=math.pi / 2),
                PoseGoal([self.blocks[1]], [self.places[1]], 0.4, symmetry=math.pi / 2)]


def move(bench, obj, target):
    pybullet.resetBasePositionAndOrientation(obj.body, (target.x, target.y, 0.02), (0, 0, 0, 1),
                                             physicsClientId=bench.scene.client)


def test_goals_are_met_in_order_and_stay_met(bench):
    task = TwoRows()
    assert task.reset(bench) == "two-rows" and task.progress(bench) == 0.0
    assert task.ideal_actions == 4
    move(bench, task.blocks[1], task.places[1])
    assert task.progress(bench) == 0.0, "the second goal counts only once the first is met"
    move(bench, task.blocks[1], Target(0.3, 0.0))
    move(bench, task.blocks[0], task.places[0])
    judgement = task.judge(bench, Outcome("place", True, "released", 0))
    assert judgement.sub_task_success and judgement.progress == pytest.approx(0.6) and not judgement.done
    move(bench, task.blocks[0], Target(0.3, 0.2))
    judgement = task.judge(bench, Outcome("pick", False, "nothing held", 0))
    assert judgement.progress == pytest.approx(0.6), "the first goal stays met"
    assert not task.judge(bench, Outcome("place", True, "released", 0)).sub_task_success, "no rise, no X"
    move(bench, task.blocks[1], task.places[1])
    judgement = task.judge(bench, Outcome("place", True, "released", 0))
    assert judgement.done and judgement.progress == pytest.approx(1.0)


def test_the_episode_ends_after_max_steps_pairs():
    task = TwoRows()
    assert not task.out_of_steps(steps=5, picks=2, holding=False)
    assert not task.out_of_steps(steps=5, picks=3, holding=True), "the third pair's place is still to come"
    assert task.out_of_steps(steps=6, picks=3, holding=False)


class Crowded(TwoRows):
    """TwoRows whose first ``crowded`` layouts find no room after spawning their blocks."""

    name = "crowded"

    def __init__(self, crowded):
        super().__init__()
        self.crowded, self.layouts = crowded, 0

    def build(self, bench):
        goals = super().build(bench)
        self.layouts += 1
        if self.layouts <= self.crowded:
            raise NoRoom(f"{self.name}: no room for the blocks")
        return goals


def test_a_layout_with_no_room_is_drawn_again_on_an_empty_scene(bench):
    task = Crowded(crowded=2)
    assert task.reset(bench) == "crowded" and task.layouts == 3
    assert bench.scene.objects == task.blocks, "the crowded layouts' blocks are gone"
    assert bench.pick(0.5, 0.0, 0.0).primitive == "pick", "the gripper is made again with the scene"


def test_a_scene_with_no_room_in_any_layout_is_refused(bench):
    with pytest.raises(RomannetError, match="crowded: no room for the blocks in 10 layouts"):
        Crowded(crowded=10).reset(bench)


def test_a_ravens_task_refuses_another_workspace(cpu_sim):
    with Workbench(cpu_sim) as paper_bench, pytest.raises(RomannetError, match="needs the Ravens workspace"):
        TwoRows().reset(paper_bench)


def test_visible_cells_lie_on_the_top_of_an_uncovered_object(bench):
    below = block_at(bench, 0.5, 0.0)
    above = block_at(bench, 0.5, 0.0, z=0.04)
    side = block_at(bench, 0.5, 0.2, yaw=0.3)
    bench.scene.settle()
    assert len(visible_cells(bench, below)) == 0, "covered by the block on top"
    cells = visible_cells(bench, side)
    assert 9 <= len(cells) <= 36  # a 4 cm block at 6.25 mm a cell, inside its outline
    for i, j in cells:
        x, y = bench.grid.cell_center(i, j)
        assert math.hypot(x - 0.5, y - 0.2) < 0.028
    assert len(visible_cells(bench, above)) > 0


def test_the_ravens_workspace_looks_dark_grey(bench):
    """Ravens's workspace (ur5/workspace.urdf) is 0.2 grey; the camera sees it so where nothing stands."""
    bench.reset(0)
    color = bench.observe().color
    assert np.abs(np.median(color.reshape(-1, 3), axis=0) - 0.2 * 255).max() < 15
