import math

import numpy as np
import pytest

from romannet.ravens.bodies import BodySpec, Part, RavensObject
from romannet.ravens.goals import Goal, GoalQueue, Target, Zone, shortest_turn, yaw_error


def _obj(body: int, symmetry: float = 2 * math.pi) -> RavensObject:
    return RavensObject(body, BodySpec("b", (Part("box", (0.01, 0.01, 0.01)),), (1, 0, 0), symmetry=symmetry))


def test_yaw_error_and_shortest_turn_respect_the_symmetry():
    assert yaw_error(math.radians(95), 0.0, math.pi / 2) == pytest.approx(math.radians(5))
    assert yaw_error(3.0, 0.0, 0.0) == 0.0
    assert shortest_turn(math.radians(80), 0.0, math.pi / 2) == pytest.approx(math.radians(10))
    assert shortest_turn(math.radians(10), 0.0, 2 * math.pi) == pytest.approx(math.radians(-10))


def test_pose_goals_count_distinct_targets_unless_replace():
    objects = [_obj(1), _obj(2)]
    poses = {1: (np.array([0.5, 0.0, 0.02]), 0.0), 2: (np.array([0.505, 0.0, 0.02]), 0.1)}
    goal = Goal(objects, 1.0, targets=[Target((0.5, 0.0, 0.02))])
    queue = GoalQueue([goal])
    assert queue.score(goal, lambda o: poses[o.body], None) == pytest.approx(0.5)  # one target, one object
    goal.replace = True
    assert queue.score(goal, lambda o: poses[o.body], None) == pytest.approx(1.0)
    goal.rot_eps = 0.05
    assert queue.score(goal, lambda o: poses[o.body], None) == pytest.approx(0.5)  # yaw 0.1 rad is off
    goal.z_eps = 0.001
    poses[1] = (np.array([0.5, 0.0, 0.05]), 0.0)
    assert queue.score(goal, lambda o: poses[o.body], None) == 0.0


def test_a_zone_goal_credits_the_fraction_of_points_or_of_origins_inside():
    zone = Zone((0.5, 0.0), math.pi / 4, (0.1, 0.1))
    assert zone.contains(np.array([[0.5, 0.0], [0.575, 0.0], [0.5, 0.069]])).tolist() == [True, False, True]
    objects = [_obj(1), _obj(2)]
    points = {1: np.array([[0.5, 0.0, 0.0]] * 3), 2: np.array([[0.5, 0.0, 0.0], [0.9, 0.0, 0.0]])}
    goal = Goal(objects, 0.5, metric="zone", zone=zone)
    assert GoalQueue([goal]).score(goal, None, lambda o: points[o.body]) == pytest.approx(0.5 * 4 / 5)
    goal.by_origin = True
    origins = {1: (np.array([0.5, 0.0, 0.0]), 0.0), 2: (np.array([0.9, 0.0, 0.0]), 0.0)}
    assert GoalQueue([goal]).score(goal, lambda o: origins[o.body], None) == pytest.approx(0.25)


def test_the_queue_banks_met_goals_in_order_and_scores_only_the_current_one():
    a, b = _obj(1), _obj(2)
    poses = {1: (np.array([0.0, 0.0, 0.0]), 0.0), 2: (np.array([0.3, 0.0, 0.0]), 0.0)}
    first = Goal([a], 0.5, targets=[Target((0.3, 0.0, 0.0))])
    second = Goal([b], 0.5, targets=[Target((0.3, 0.0, 0.0))])
    queue = GoalQueue([first, second])
    assert queue.update(lambda o: poses[o.body], None) == 0.0  # b is on its target, but its goal is not current
    poses[1] = (np.array([0.3, 0.0, 0.0]), 0.0)
    assert queue.update(lambda o: poses[o.body], None) == pytest.approx(1.0) and queue.done
    poses[1] = (np.array([0.0, 0.0, 0.0]), 0.0)
    assert queue.update(lambda o: poses[o.body], None) == pytest.approx(1.0)  # banked goals stay met
