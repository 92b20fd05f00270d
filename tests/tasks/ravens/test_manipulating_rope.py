import math

import numpy as np
import pybullet
import pytest

from romannet.tasks.ravens.base import RAVENS_COLORS
from romannet.tasks.ravens.manipulating_rope import BEADS, END_BEAD_COLOR, SIDE, SPACING, TOLERANCE, rope_points


def bead_positions(bench, task):
    return np.array([bench.scene.pose(bead)[0] for bead in task.goals[0].objects])


def place_points(task):
    return np.array([(target.x, target.y) for target in task.goals[0].targets])


def test_the_sizes_are_ravens():
    assert abs(SIDE - 0.283) < 5e-4 and abs(SPACING - 0.0141) < 1e-4 and TOLERANCE == 0.02
    arc = rope_points(math.pi)
    assert arc.shape == (BEADS, 2) and np.allclose(arc.mean(axis=0), 0.0)
    steps = np.diff(arc, axis=0)
    assert np.linalg.norm(steps, axis=1) == pytest.approx(np.full(BEADS - 1, SPACING))
    assert steps[0] @ steps[-1] == pytest.approx(-SPACING**2), "bent by half a turn: the end links run opposite"


def test_the_camera_sees_ravens_balls_where_the_beads_collide_as_1_cm_cubes(bench, episode):
    task = episode("manipulating-rope", 0)
    seen = bench.observe().height
    table = float(np.median(seen))
    bead = task.goals[0].objects[BEADS // 2]
    x, y, z = bench.scene.pose(bead)[0]
    assert z == pytest.approx(0.005, abs=1e-3), "the cube rests on the table"
    assert bench.surface_height(x, y) - table == pytest.approx(0.0125, abs=0.002), "a ball 1.5 cm across on top"
    assert bead.shape.size == (0.01, 0.01, 0.01) and bead.shape.ball_radius == 0.0075


def test_a_rope_of_20_beads_lies_bent_on_the_table_with_no_credit_beside_a_drawn_square(bench, episode):
    for seed in range(3):
        task = episode("manipulating-rope", seed)
        assert task.progress(bench) == 0.0 and task.max_steps == 20
        (square,) = bench.scene.fixtures
        assert square.shape.name == "square-outline"
        assert pybullet.getContactPoints(bodyA=square.body, physicsClientId=bench.scene.client) == ()
        beads = bead_positions(bench, task)
        assert len(beads) == BEADS and {bead.shape.size for bead in task.goals[0].objects} == {(0.01, 0.01, 0.01)}
        colors = [bead.color for bead in task.goals[0].objects]
        assert colors[0] == colors[-1] == END_BEAD_COLOR and set(colors[1:-1]) == {RAVENS_COLORS["red"]}, "ends show"
        assert np.all(np.abs(beads[:, 2] - 0.005) < 1e-3), "every bead rests on the table"
        gaps = np.linalg.norm(np.diff(beads[:, :2], axis=0), axis=1)
        assert gaps == pytest.approx(np.full(BEADS - 1, SPACING), abs=1e-3)
        places = place_points(task)
        assert np.linalg.norm(places[-1] - places[0]) == pytest.approx(SIDE - SPACING)
        assert np.linalg.norm(beads[:, None, :2] - places[None], axis=2).min() > TOLERANCE


def test_credit_is_a_twentieth_a_bead_at_its_place_the_rope_either_way_round(bench, episode, teleport):
    task = episode("manipulating-rope", 1)
    beads, places = task.goals[0].objects, place_points(task)
    for bead, (x, y) in zip(beads[:10], places[::-1][:10], strict=True):  # half the rope, the other way round
        teleport(bead, x, y, 0.005)
    assert task.progress(bench) == pytest.approx(0.5)
    x, y = places[-1]
    teleport(beads[0], x + 0.9 * TOLERANCE, y, 0.005)
    assert task.progress(bench) == pytest.approx(0.5), "within the tolerance"
    teleport(beads[0], x + 1.1 * TOLERANCE, y, 0.005)
    assert task.progress(bench) == pytest.approx(0.45)
    teleport(beads[19], *places[-1], 0.005)
    assert task.progress(bench) == pytest.approx(0.5), "bead 19 takes place 19 - 0 as well as place 19"
    teleport(beads[18], *places[-1], 0.005)
    assert task.progress(bench) == pytest.approx(0.5), "one bead a place, and bead 18 may not take bead 0's"


def test_the_oracle_lays_the_rope_along_the_open_side_the_beads_still_joined(bench, episode):
    task = episode("manipulating-rope", 5)
    snap = lambda action: action  # noqa: E731 (the world action as it is)
    for _ in range(2 * task.max_steps):
        action = task.oracle(bench, snap)
        judgement = task.judge(bench, getattr(bench, action.primitive)(action.x, action.y, action.theta))
        if judgement.done:
            break
    assert judgement.done and judgement.progress > 0.99
    beads = bead_positions(bench, task)
    assert np.all(np.isfinite(beads))
    assert np.linalg.norm(np.diff(beads[:, :2], axis=0), axis=1).max() < SPACING + 0.002, "no joint torn"
