import math

import pybullet
import pytest

from romannet.tasks import make_task
from romannet.tasks.ravens.base import RAVENS_COLORS, STAND_BROWNS, planar_pose


def put(bench, obj, target, z):
    pybullet.resetBasePositionAndOrientation(obj.body, (target.x, target.y, z),
                                             pybullet.getQuaternionFromEuler((0, 0, target.yaw + math.pi / 2)),
                                             physicsClientId=bench.scene.client)


def test_a_stand_and_six_rainbow_blocks_in_three_rows(bench):
    task = make_task("stack-block-pyramid")
    assert task.reset(bench) == "stack-block-pyramid" and task.progress(bench) == 0.0
    plates = bench.scene.fixtures
    assert [f.shape.name for f in plates] == ["stand-plate"] * 3
    assert [plate.color for plate in plates] == list(STAND_BROWNS), "Ravens's stand.urdf: light, mid, dark brown"
    middle = task.goals[1].targets
    for plate, y in zip(plates, (-0.05, 0.0, 0.05), strict=True):
        where = middle[0].compose(0.0, 0.025 + y)  # the plates' centres, from the middle row's first place
        assert math.dist((where.x, where.y), (planar_pose(bench, plate).x, planar_pose(bench, plate).y)) < 1e-6
    rows = [[obj.color for obj in goal.objects] for goal in task.goals]
    names = {color: name for name, color in RAVENS_COLORS.items()}
    assert [[names[c] for c in row] for row in rows] == [["purple", "blue", "green"], ["yellow", "orange"], ["red"]]
    assert [goal.reward for goal in task.goals] == pytest.approx([1 / 2, 1 / 3, 1 / 6])
    assert task.ideal_actions == 12 and task.max_steps == 12
    bottom = task.goals[0].targets
    assert math.dist((bottom[0].x, bottom[0].y), (bottom[2].x, bottom[2].y)) == pytest.approx(0.1)


def test_rows_count_one_after_the_other(bench):
    task = make_task("stack-block-pyramid")
    task.reset(bench)
    bottom, middle, top = task.goals
    put(bench, middle.objects[0], middle.targets[0], 0.065)
    assert task.progress(bench) == 0.0, "the middle row counts once the bottom row stands"
    for obj, target in zip(bottom.objects, reversed(bottom.targets), strict=True):
        put(bench, obj, target, 0.025)
    assert task.progress(bench) == pytest.approx(1 / 2 + 1 / 6)
    put(bench, top.objects[0], top.targets[0], 0.105)
    assert task.progress(bench) == pytest.approx(1 / 2 + 1 / 6)
    put(bench, middle.objects[1], middle.targets[1], 0.065)
    assert task.progress(bench) == pytest.approx(1.0)


def test_the_oracle_builds_the_pyramid(bench):
    task = make_task("stack-block-pyramid")
    bench.reset(3)
    task.reset(bench)
    totals = []
    for _ in range(task.ideal_actions):
        action = task.oracle(bench, lambda action: action)
        totals.append(task.judge(bench, getattr(bench, action.primitive)(action.x, action.y, action.theta)).progress)
    assert totals[-1] == pytest.approx(1.0)
    assert totals[1::2] == pytest.approx([k / 6 for k in range(1, 7)]), "each place adds a sixth"
