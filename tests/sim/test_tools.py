"""The Ravens tools: the spatula (sweeping) and a suction cup dragging blocks joined into a rope."""

import dataclasses

import numpy as np
import pytest

from romannet.sim.shapes import box_shape
from romannet.sim.workbench import DRAG_LIFT, Workbench

SMALL = box_shape("small-test-cube", 0.01, 0.01, 0.01)


def test_the_spatula_sweeps_a_small_cube_along_just_above_the_table_and_holds_nothing(cpu_sim):
    with Workbench(dataclasses.replace(cpu_sim, gripper="spatula"), seed=0) as bench:
        cube = bench.scene.spawn(SMALL, (0.0, 0.0, 0.0))
        heights = []
        original = bench.gripper.move

        def recording_move(*args, **kwargs):
            reached = original(*args, **kwargs)
            heights.append(float(bench.gripper.tool_position()[2]))
            return reached

        bench.gripper.move = recording_move
        bench.push(-0.03, 0.0, 0.0)
        position = bench.scene.pose(cube)[0]
        assert 0.05 < position[0] < 0.09 and abs(position[1]) < 0.01, "swept along +x with the blade"
        assert 0.002 < heights[1] < 0.005, "the blade's edge slid about 3.5 mm above the table"
        outcome = bench.pick(*position[:2], 0.0)
        assert not outcome.success and bench.held_object() is None


def test_a_bead_joined_to_another_drags_it_to_the_place(ravens_sim):
    with Workbench(ravens_sim, seed=0) as bench:
        bead = box_shape("test-bead", 0.01, 0.01, 0.01)
        first = bench.scene.spawn(bead, (0.5, 0.0, 0.0))
        second = bench.scene.spawn(bead, (0.514, 0.0, 0.0))
        bench.scene.join(first, second, (0.507, 0.0, 0.005), max_force=100.0)
        assert bench.scene.is_joined(first) and bench.scene.is_joined(second)
        assert bench.pick(0.5, 0.0, 0.0).success and bench.held_object() is first
        assert bench.scene.pose(first)[0][2] == pytest.approx(0.005 + DRAG_LIFT, abs=0.005), "lifted 2 cm only"
        assert np.linalg.norm(bench.gripper.tool_position()[:2] - (0.5, 0.0)) < 0.01, "not parked: still over it"
        assert bench.place(0.6, 0.1, 0.0).success
        a, b = bench.scene.pose(first)[0], bench.scene.pose(second)[0]
        assert np.linalg.norm(a[:2] - (0.6, 0.1)) < 0.01
        assert np.linalg.norm(a - b) == pytest.approx(0.014, abs=0.002), "the joint held: dragged along"
