"""What every task shares: its primitives, its sub-task indicator X and task progress P, the trial's end, and a
look-ahead helper for the scripted oracles.

A task owns no simulator: it sets up a :class:`~romannet.sim.workbench.Workbench`, judges each primitive's
outcome, and knows when the goal is reached. The paper's reward (eq. 3) needs X (the primitive succeeded) and P
in [0, 1] (progress towards the overall goal); each task defines both.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
import pybullet

from romannet.errors import RomannetError
from romannet.sim.actions import WorldAction
from romannet.sim.config import WorkbenchConfig
from romannet.sim.scene import SceneObject
from romannet.sim.workbench import Outcome, Workbench

#: The paper's cutoff: a trial ends after this many consecutive failed actions.
CONSECUTIVE_FAILURES_CUTOFF = 10
#: The splits a trial is drawn from (the Ravens protocol: training and test episodes).
MODES = ("train", "test")


@dataclass(frozen=True)
class Judgement:
    """A task's verdict on one executed primitive."""

    #: X: the sub-task indicator (push perturbed, pick raised a block, place raised the stack...).
    sub_task_success: bool
    #: P in [0, 1] after the action.
    progress: float
    #: The task's goal is reached.
    done: bool


class Task:
    """Base of the simulated tasks; one subclass per task file."""

    name: str = ""
    #: The benchmark the task belongs to: "paper" (the paper's own three) or "ravens" (Ravens-10).
    suite: str = "paper"
    #: The primitives the task uses, in the order the networks see them.
    primitives: tuple[str, ...] = ("push", "pick")
    #: The workbench the task is set up for; a run's preset overrides it (see :func:`romannet.config.load_config`).
    default_workbench: WorkbenchConfig = WorkbenchConfig()
    #: Whether the environment's reward is the increment of P, so that P is the episode's partial-credit total
    #: (the Ravens tasks); otherwise the reward is X, the paper's baseline.
    partial_credit: bool = False
    #: Consecutive failed actions that end a trial (the paper's protocol); None: a trial runs to its goal or its
    #: step cap (the Ravens protocol).
    failure_cutoff: int | None = CONSECUTIVE_FAILURES_CUTOFF
    #: The split of the trials to come, one of ``MODES`` (see :meth:`set_mode`).
    mode: str = "train"
    #: Whether the task judges from what the bench observes and the primitives' outcomes alone, never from the
    #: simulator's state, so that it runs on a real robot's bench as well (``romannet robot``; see sim/bench.py).
    on_robot: bool = False
    #: Raised by one whenever a change to the task's scene or oracle changes what a recorded demonstration shows;
    #: demonstrations recorded with another revision are refused (``DemoFolder.check_revision``).
    revision: int = 1

    def set_mode(self, mode: str) -> None:
        """Draw the next trials from split ``mode`` ("train" or "test"). Only a task whose splits differ reads it
        (assembling-kits keeps some shapes for test trials); the others draw both alike."""
        if mode not in MODES:
            raise RomannetError(f"unknown mode {mode!r} (expected one of {', '.join(MODES)})")
        self.mode = mode

    def reset(self, bench: Workbench, case: str | None = None) -> str:
        """Set up a new trial on ``bench`` (already reset with the trial's seed); returns the case name."""
        raise NotImplementedError

    @property
    def ideal_actions(self) -> int:
        """The fewest actions that can reach the goal from this trial's start (for action efficiency)."""
        raise NotImplementedError

    def judge(self, bench: Workbench, outcome: Outcome) -> Judgement:
        """X, P and done after ``outcome``; may change the scene (a picked block leaves in the clutter tasks)."""
        raise NotImplementedError

    def progress(self, bench: Workbench) -> float:
        """P in [0, 1] now."""
        raise NotImplementedError

    def oracle(self, bench: Workbench, snap: Snap) -> WorldAction:
        """The scripted expert's next action, from the simulator's true state.

        ``snap`` maps a world action onto the action grid the caller can execute (the nearest cell and rotation
        of a pixel action); the oracle looks ahead with snapped actions, so what it checks is what will run.
        """
        raise NotImplementedError

    def allowed_primitives(self, bench: Workbench) -> tuple[str, ...]:
        """Primitives the state allows: place while holding, push and pick (those the task has) otherwise."""
        if bench.held_object() is not None:
            return ("place",) if "place" in self.primitives else ()
        return tuple(p for p in self.primitives if p != "place")

    def step_cap(self) -> int:
        """Most actions a trial may take: ten times the ideal, and never fewer than twice the paper's failure
        cutoff, so a one-action goal still leaves room for a run of failures before it."""
        return max(10 * self.ideal_actions, 2 * CONSECUTIVE_FAILURES_CUTOFF)

    def out_of_steps(self, steps: int, picks: int, holding: bool) -> bool:
        """Whether the trial has used up its actions, after ``steps`` actions of which ``picks`` were picks."""
        return steps >= self.step_cap()


Snap = Callable[[WorldAction], WorldAction]
T = TypeVar("T")

#: Widest grasp (m) the oracles try: the jaws open 0.085 m and need a little room on each side.
_GRASPABLE_WIDTH = 0.078


def look_ahead(bench: Workbench, action: WorldAction, judge: Callable[[Outcome], T]) -> T:
    """Execute ``action``, judge its outcome with the scene as the action left it, and undo it all."""
    snapshot = bench.snapshot()
    try:
        return judge(bench.act(action))
    finally:
        bench.restore(snapshot)


def try_action(bench: Workbench, action: WorldAction) -> Outcome:
    """What would happen: the outcome of ``action``, undone."""
    return look_ahead(bench, action, lambda outcome: outcome)


def wrap_angle(theta: float) -> float:
    """theta in [0, 2 pi)."""
    return theta % (2 * math.pi)


def footprint(bench: Workbench, obj: SceneObject) -> np.ndarray:
    """The block's hull points seen from above: (N, 2) x, y in metres."""
    position, orientation = bench.scene.pose(obj)
    rotation = np.array(pybullet.getMatrixFromQuaternion(orientation)).reshape(3, 3)
    return (obj.shape.points @ rotation.T + position)[:, :2]


def grasp_candidates(bench: Workbench, obj: SceneObject, snap: Snap) -> list[WorldAction]:
    """Top-down grasps of ``obj``: jaws across its narrow directions (narrowest first), at the centre of its
    footprint along each, snapped to the action grid."""
    points = footprint(bench, obj)
    actions = []
    for degrees in sorted(range(0, 180, 5), key=lambda d: _width(points, math.radians(d))):
        theta = math.radians(degrees)
        if _width(points, theta) > _GRASPABLE_WIDTH:
            break
        axis, across = np.array([math.cos(theta), math.sin(theta)]), np.array([-math.sin(theta), math.cos(theta)])
        along_axis, along_across = points @ axis, points @ across
        centre = (axis * (along_axis.max() + along_axis.min()) + across * (along_across.max() + along_across.min())) / 2
        action = snap(WorldAction("pick", float(centre[0]), float(centre[1]), theta))
        if action not in actions:
            actions.append(action)
    return actions


def push_candidates(bench: Workbench, obj: SceneObject, others: list[SceneObject], snap: Snap) -> list[WorldAction]:
    """Pushes that move ``obj`` away from its neighbours: start just behind it, push through its centre,
    the direction straight away from the nearest neighbour first, then the other three quarter turns."""
    points = footprint(bench, obj)
    centre = points.mean(axis=0)
    neighbours = [footprint(bench, other).mean(axis=0) for other in others if other is not obj]
    if neighbours:
        nearest = min(neighbours, key=lambda c: float(np.linalg.norm(c - centre)))
        away = math.atan2(centre[1] - nearest[1], centre[0] - nearest[0])
    else:
        away = math.atan2(-centre[1], -centre[0])  # towards the workspace centre
    actions = []
    for turn in (0.0, math.pi / 2, -math.pi / 2, math.pi):
        theta = away + turn
        direction = np.array([math.cos(theta), math.sin(theta)])
        behind = float(((points - centre) @ -direction).max())  # extent of the block behind its centre
        start = centre - direction * (behind + 0.02)
        if not bench.config.workspace.contains(float(start[0]), float(start[1]), margin=0.005):
            continue
        actions.append(snap(WorldAction("push", float(start[0]), float(start[1]), wrap_angle(theta))))
    return actions


def _width(points: np.ndarray, theta: float) -> float:
    projection = points @ np.array([math.cos(theta), math.sin(theta)])
    return float(projection.max() - projection.min())
