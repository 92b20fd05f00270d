"""Block stacking: 10 cubes of 5 cm placed apart at random positions and yaws; done when a stack of the goal
height (2 to 5) stands. Push, pick and place.

X: push perturbed the scene, pick raised a cube, place increased the stack height. P: the tallest stack's height
over the goal height, so picking a cube off the stack (progress reversal) lowers P.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet

from romannet.sim.scene import SceneObject
from romannet.sim.workbench import Outcome, Workbench
from romannet.tasks.base import (
    Judgement,
    Snap,
    Task,
    WorldAction,
    grasp_candidates,
    look_ahead,
    push_candidates,
)

#: The paper's goal heights are 2 to 5; a taller stack would leave the camera's view near the workspace's edge.
MAX_GOAL_HEIGHT = 5


class BlockStacking(Task):
    """Stack cubes to ``goal_height``."""

    name = "block-stacking"
    primitives = ("push", "pick", "place")

    def __init__(self, goal_height: int = 4, cubes: int = 10) -> None:
        highest = min(MAX_GOAL_HEIGHT, cubes)
        if not 2 <= goal_height <= highest:
            raise ValueError(f"goal height must be between 2 and {highest} ({cubes} cubes), got {goal_height}")
        self.goal_height = goal_height
        self.cubes = cubes
        self._height = 0

    def reset(self, bench: Workbench, case: str | None = None) -> str:
        bench.scatter(self.cubes, "cube")
        self._height = bench.stack_height().blocks
        return f"stack-{self.goal_height}"

    @property
    def ideal_actions(self) -> int:
        return 2 * (self.goal_height - 1)

    def progress(self, bench: Workbench) -> float:
        return min(bench.stack_height().blocks / self.goal_height, 1.0)

    def judge(self, bench: Workbench, outcome: Outcome) -> Judgement:
        height = bench.stack_height().blocks
        if outcome.primitive == "place":
            success = outcome.success and height > self._height
        else:
            success = outcome.success
        self._height = height
        return Judgement(success, min(height / self.goal_height, 1.0), done=height >= self.goal_height)

    def oracle(self, bench: Workbench, snap: Snap) -> WorldAction:
        """Holding: place on top of the tallest stack, the cube's yaw aligned with the top cube's; empty: pick a
        cube that is not in the tallest stack. Every choice is looked ahead."""
        height = bench.stack_height().blocks
        if bench.held_object() is not None:
            places = self._place_candidates(bench, snap)
            for action in places:
                if look_ahead(bench, action, lambda _: bench.stack_height().blocks > height):
                    return action
            return places[0]
        top = bench.stack_top()
        cubes = [obj for obj in bench.objects_in_workspace() if obj is not top or height == 1]
        if height == 1 and top is not None:  # keep the most central cube as the base of the stack
            cubes = [obj for obj in cubes if obj is not top]
        centre = np.zeros(2) if top is None else bench.scene.pose(top)[0][:2]
        cubes.sort(key=lambda obj: float(np.linalg.norm(bench.scene.pose(obj)[0][:2] - centre)))
        for obj in cubes:
            for action in grasp_candidates(bench, obj, snap):
                if look_ahead(bench, action, lambda o: o.success and bench.stack_height().blocks >= height):
                    return action
        objects = bench.objects_in_workspace()
        pushes = [p for obj in objects for p in push_candidates(bench, obj, objects, snap)]
        return pushes[0] if pushes else snap(WorldAction("push", 0.0, 0.0, 0.0))

    def _place_candidates(self, bench: Workbench, snap: Snap) -> list[WorldAction]:
        """Places that put the held cube's centre on the top cube's, best-aligned yaw first."""
        top = bench.stack_top()
        offset, held_yaw = bench.gripper.held_offset()
        target = np.zeros(2) if top is None else bench.scene.pose(top)[0][:2]
        top_yaw = 0.0 if top is None else _yaw(bench, top)
        candidates = []
        for degrees in range(0, 360, 5):
            theta = math.radians(degrees)
            misalignment = abs(((theta + held_yaw - top_yaw) + math.pi / 4) % (math.pi / 2) - math.pi / 4)
            rotation = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
            tool = target - rotation @ offset
            action = snap(WorldAction("place", float(tool[0]), float(tool[1]), theta))
            candidates.append((misalignment, degrees, action))
        ordered = []
        for _, _, action in sorted(candidates, key=lambda c: (c[0], c[1])):
            if action not in ordered:
                ordered.append(action)
        return ordered[:6]


def _yaw(bench: Workbench, obj: SceneObject) -> float:
    return float(pybullet.getEulerFromQuaternion(bench.scene.pose(obj)[1])[2])
