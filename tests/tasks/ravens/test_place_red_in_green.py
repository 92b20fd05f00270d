import pybullet
import pytest

from romannet.tasks import make_task
from romannet.tasks.ravens.base import RAVENS_COLORS, planar_pose
from romannet.tasks.ravens.place_red_in_green import DISTRACTORS


def test_episodes_have_1_to_3_green_bowls_as_many_red_blocks_at_most_and_distractors(bench):
    task = make_task("place-red-in-green")
    counts, confusers = set(), 0
    for seed in range(6):
        bench.reset(seed)
        assert task.reset(bench) == "place-red-in-green" and task.progress(bench) == 0.0
        (goal,) = task.goals
        bowls = [f for f in bench.scene.fixtures if f.color == RAVENS_COLORS["green"]]
        blocks = [o for o in bench.scene.objects if o.color == RAVENS_COLORS["red"]]
        assert goal.objects == blocks and 1 <= len(blocks) <= len(bowls) <= 3
        assert {obj.shape.name for obj in bench.scene.objects} == {"block"}
        assert all(obj.shape.size == (0.04, 0.04, 0.04) for obj in bench.scene.objects)
        distractors = len(bench.scene.objects) + len(bench.scene.fixtures) - len(bowls) - len(blocks)
        assert distractors <= DISTRACTORS
        assert all(o in blocks or o.color != RAVENS_COLORS["red"] for o in bench.scene.objects), "no red distractor"
        assert all(f in bowls or f.color != RAVENS_COLORS["green"] for f in bench.scene.fixtures), "nor green bowl"
        confusers += sum(o.color == RAVENS_COLORS["green"] for o in bench.scene.objects)
        confusers += sum(f.color == RAVENS_COLORS["red"] for f in bench.scene.fixtures)
        assert task.ideal_actions == 2 * len(blocks)
        counts.add((len(bowls), len(blocks)))
    assert len(counts) > 1
    assert confusers > 0, "Ravens's distractors: green blocks and red bowls"


def test_a_red_block_counts_inside_a_green_bowl_whatever_its_yaw(bench):
    task = make_task("place-red-in-green")
    bench.reset(2)
    task.reset(bench)
    (goal,) = task.goals
    bowl = goal.targets[0]
    block = goal.objects[0]
    client = bench.scene.client
    pybullet.resetBasePositionAndOrientation(block.body, (bowl.x + 0.03, bowl.y, 0.02),
                                             pybullet.getQuaternionFromEuler((0, 0, 0.4)), physicsClientId=client)
    assert task.progress(bench) == pytest.approx(1 / len(goal.objects))
    pybullet.resetBasePositionAndOrientation(block.body, (bowl.x + 0.07, bowl.y, 0.02), (0, 0, 0, 1),
                                             physicsClientId=client)
    assert task.progress(bench) == 0.0, "outside the bowl"


def test_bowls_are_fixtures_the_suction_cup_does_not_pick(bench):
    task = make_task("place-red-in-green")
    task.reset(bench)
    bowl = next(f for f in bench.scene.fixtures if f.color == RAVENS_COLORS["green"])
    position, _ = bench.scene.pose(bowl)
    wall = (position[0] + 0.054, position[1])
    outcome = bench.pick(*wall, 0.0)
    assert not outcome.success and bench.held_object() is None
    assert planar_pose(bench, bowl).x == pytest.approx(position[0])


def test_the_oracle_puts_every_red_block_in_a_bowl(bench):
    task = make_task("place-red-in-green")
    bench.reset(4)
    task.reset(bench)
    for _ in range(task.ideal_actions):
        action = task.oracle(bench, lambda action: action)
        judgement = task.judge(bench, getattr(bench, action.primitive)(action.x, action.y, action.theta))
        assert judgement.sub_task_success
    assert judgement.done and judgement.progress == pytest.approx(1.0)
