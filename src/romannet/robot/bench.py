"""A robot's workbench: a camera backend's frames made into the maps, and the paper's three primitives built on the
arm commands, behind the interface the environment drives (:class:`~romannet.sim.bench.Bench`), so that the tasks
that run on a robot, the environments, the learners and the evaluation use it as they use the simulated workbench.

The primitives are the simulated workbench's (its constants: :mod:`romannet.sim.workbench`), in the base frame
(the workspace's x and y; heights above the table plus ``table_z``), each a plan of top-down linear moves that the
safety envelope checks whole before the first one is sent:

- push: the tool goes to the travel height above (x, y), down (guarded) to 1 cm above the table or the first
  contact, 0.10 m along theta, back up and home; closed jaws (a suction cup pushes with its rim). Success: the
  height map changed (VPG's change detection).
- pick: jaws opened (or the valve closed), down (guarded) to 3 cm below the surface height at (x, y) (no lower than
  5 mm above the table), grip, up and home. Success: the vacuum sensor (the gripper's object detection) says a part
  is held.
- place: down (guarded) towards 1 cm above the surface height at (x, y) until what the tool holds touches, release,
  up and home. Success: the tool no longer holds it; the outcome says where it was let go.

The travel height is ``arm.travel_height`` above the table, or higher where the height map is higher within 7 cm.
Between primitives the tool waits at ``arm.home``, out of the camera's view, with what it holds.

A move the envelope refuses fails the action, in one line naming the limit, with nothing moved. A protective stop or
a lost connection (:class:`~romannet.robot.arm.ArmStopped`) fails the action and sets ``stopped``: nothing more is
sent, and the commands stop the run (a training run with a checkpoint).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from romannet.errors import RomannetError
from romannet.files import one_line
from romannet.robot.arm import Arm, ArmStopped, Move, ToolPose
from romannet.robot.camera import CameraBackend, Projector
from romannet.robot.config import RobotConfig
from romannet.robot.safety import UnsafeTarget, check_move, check_plan
from romannet.sim import PRIMITIVES
from romannet.sim.actions import WorldAction
from romannet.sim.camera import CameraImage
from romannet.sim.config import HeightmapConfig, WorkbenchConfig
from romannet.sim.heightmap import MapGrid, change_threshold_cells, changed_cells, clearance_height, surface_height
from romannet.sim.workbench import (
    APPROACH_MARGIN,
    FOOTPRINT_RADIUS,
    PLACE_CLEARANCE,
    PUSH_HEIGHT,
    PUSH_LENGTH,
    Observation,
    Outcome,
    check_pose,
    grasp_height,
)


@dataclass(frozen=True)
class HeldItem:
    """What a robot's tool holds: the item picked at (x, y) (m); the robot knows no more of it."""

    x: float
    y: float


class RobotBench:
    """The bench of a robot: ``camera`` for the maps, ``arm`` for the primitives (None: a dry run, which moves
    nothing), ``robot`` for the frames, speeds and envelope; the maps on the grid of ``heightmap`` over the
    workspace."""

    def __init__(self, robot: RobotConfig, heightmap: HeightmapConfig, camera: CameraBackend,
                 arm: Arm | None) -> None:
        self.robot, self.camera, self.arm = robot, camera, arm
        self.config = WorkbenchConfig(workspace=robot.workspace, heightmap=heightmap, gripper=robot.tool.kind)
        self.grid = MapGrid(heightmap.resolution, robot.workspace)
        self.projector = Projector(self.grid, heightmap.max_height, robot.table_z)
        self.change_threshold = change_threshold_cells(self.grid.resolution)
        #: Why the arm stopped (a protective stop, a lost connection), once it has.
        self.stopped: str | None = None
        self._held: HeldItem | None = None
        self._observation: Observation | None = None

    # -- the bench's interface -----------------------------------------------------------------------------------

    def start(self) -> None:
        """Release the tool and go home: a run's first commands."""
        arm = self._arm("start")
        arm.release()
        self._send(arm, self._home())

    def reset(self, seed: int) -> None:
        """A new trial: the scene is as the last one left it; the next observation is a new frame."""
        self._observation = None

    def observe(self) -> Observation:
        """The maps of the camera's frame (a new frame after each action and reset)."""
        if self._observation is None:
            frame = self.camera.capture()
            color, height = self.projector.maps(frame)
            self._observation = Observation(color, height, CameraImage(frame.color, frame.depth))
        return self._observation

    def held_object(self) -> HeldItem | None:
        return self._held

    def act(self, action: WorldAction) -> Outcome:
        """Execute a primitive (see the module's docstring)."""
        primitive = action.primitive
        if primitive not in PRIMITIVES:
            raise RomannetError(f"unknown primitive {primitive!r} (expected one of {', '.join(PRIMITIVES)})")
        check_pose(primitive, action.x, action.y, action.theta, self.config.workspace)
        arm = self._arm(primitive)
        if (primitive == "place") != (self._held is not None):
            state = "holds nothing" if self._held is None else "holds an item; place it first"
            raise RomannetError(f"{primitive}: the tool {state}")
        before = self.observe().height
        primitives: dict[str, Callable[[Arm, WorldAction, np.ndarray], Outcome]] = {
            "push": self._push, "pick": self._pick, "place": self._place}
        try:
            return primitives[primitive](arm, action, before)
        except UnsafeTarget as exc:  # the plan is checked whole before its first move: nothing moved
            return Outcome(primitive, False, str(exc), 0)
        except ArmStopped as exc:
            self.stopped = one_line(exc)
            self._observation = None
            return Outcome(primitive, False, f"the arm stopped: {self.stopped}", 0)

    def close(self) -> None:
        self.camera.close()
        if self.arm is not None:
            self.arm.close()

    # -- the primitives -------------------------------------------------------------------------------------------

    def _push(self, arm: Arm, action: WorldAction, before: np.ndarray) -> Outcome:
        above = self._above(action, before)
        start = above.moved(z=self.robot.table_z + PUSH_HEIGHT)
        along = (PUSH_LENGTH * math.cos(action.theta), PUSH_LENGTH * math.sin(action.theta))
        end = start.moved(*along)
        self._check([self._free(above), self._guarded(start), self._slow(end), self._free(end.moved(z=above.z))])
        if self.robot.tool.kind == "parallel-jaw":
            arm.grip()  # closed jaws push
        self._send(arm, self._free(above))
        self._send(arm, self._guarded(start))
        end = end.moved(z=arm.tool_pose().z)  # at the height the descent stopped at
        self._send(arm, self._slow(end))
        self._send(arm, self._free(end.moved(z=above.z)))
        self._send(arm, self._home())
        changed = self._changed(before)
        success = changed > self.change_threshold
        return Outcome("push", success, "perturbed the scene" if success else "no change detected", changed)

    def _pick(self, arm: Arm, action: WorldAction, before: np.ndarray) -> Outcome:
        above = self._above(action, before)
        surface = surface_height(before, self.grid, action.x, action.y)
        grasp = above.moved(z=self.robot.table_z + grasp_height(surface))
        plan = [self._free(above), self._guarded(grasp), self._free(above), self._home()]
        self._check(plan)
        arm.release()
        self._send(arm, plan[0])
        self._send(arm, plan[1])
        arm.grip()
        for move in plan[2:]:
            self._send(arm, move)
        holding = arm.holding()
        if not holding:
            arm.release()  # the valve closed (the jaws open) again
        changed = self._changed(before)
        if not holding:
            return Outcome("pick", False, "nothing held after lifting", changed)
        self._held = HeldItem(action.x, action.y)
        sensor = "the vacuum sensor" if self.robot.tool.kind == "suction" else "the gripper"
        return Outcome("pick", True, f"holding an item ({sensor})", changed)

    def _place(self, arm: Arm, action: WorldAction, before: np.ndarray) -> Outcome:
        above = self._above(action, before)
        release = above.moved(z=self.robot.table_z + surface_height(before, self.grid, action.x, action.y)
                              + PLACE_CLEARANCE)
        plan = [self._free(above), self._guarded(release), self._free(above), self._home()]
        self._check(plan)
        self._send(arm, plan[0])
        self._send(arm, plan[1])
        arm.release()
        where = arm.tool_pose()
        for move in plan[2:]:
            self._send(arm, move)
        released = not arm.holding()
        if released:
            self._held = None
        changed = self._changed(before)
        position = (where.x, where.y, where.z - self.robot.table_z)
        detail = "released the item" if released else "the item stayed on the tool"
        return Outcome("place", released, detail, changed, object_position=position)

    # -- moves ------------------------------------------------------------------------------------------------------

    def _above(self, action: WorldAction, height: np.ndarray) -> ToolPose:
        """The tool above (x, y) at the travel height, or higher than what the map shows within 7 cm."""
        clearance = clearance_height(height, self.grid, action.x, action.y, FOOTPRINT_RADIUS) + APPROACH_MARGIN
        z = self.robot.table_z + max(self.robot.arm.travel_height, clearance)
        return ToolPose(action.x, action.y, z, action.theta)

    def _free(self, pose: ToolPose) -> Move:
        return Move(pose, self.robot.arm.speed, self.robot.arm.acceleration)

    def _slow(self, pose: ToolPose) -> Move:
        return Move(pose, self.robot.arm.approach_speed, self.robot.arm.acceleration)

    def _guarded(self, pose: ToolPose) -> Move:
        return Move(pose, self.robot.arm.approach_speed, self.robot.arm.acceleration, guarded=True)

    def _home(self) -> Move:
        return self._free(ToolPose(*self.robot.arm.home))

    def _check(self, plan: list[Move]) -> None:
        """The plan and the way home, checked whole before anything moves."""
        check_plan(self.robot.envelope, [*plan, self._home()])

    def _send(self, arm: Arm, move: Move) -> bool:
        check_move(self.robot.envelope, move)  # again: some moves follow where the last one stopped
        return arm.move(move)

    def _arm(self, what: str) -> Arm:
        if self.arm is None:
            raise RomannetError(f"{what}: a dry run moves nothing (no arm is connected)")
        if self.stopped is not None:
            raise RomannetError(f"{what}: the arm stopped ({self.stopped}); nothing more is sent")
        return self.arm

    def _changed(self, before: np.ndarray) -> int:
        """A new frame; the height-map cells that changed since ``before``."""
        self._observation = None
        return changed_cells(before, self.observe().height)
