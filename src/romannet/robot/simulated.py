"""The simulated robot (``--arm sim``, ``--camera sim``): the arm commands and the camera frames of the real
backends, executed and rendered in a PyBullet workbench, so that the robot commands run end to end without
hardware through the code the real backends use.

The simulated world is a :class:`~romannet.sim.workbench.Workbench` (its frame: the table top at z = 0) in which the
robot's base frame stands at ``sim.base`` (axes parallel, so its z is minus ``table_z``), the workspace moved with
it. The arm is the workbench's floating end effector, its tool point the TCP: a move drives it in a straight line at
the commanded speed (the acceleration is not simulated) and a guarded one stops on contact, as the workbench's
own primitives do. The camera is the workbench's first camera view, its pose the true one unless a calibration is
given. For ``romannet robot calibrate`` the world can carry an ArUco marker on the tool.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pybullet

from romannet.errors import RomannetError
from romannet.robot.arm import ArmStopped, Move, ToolPose
from romannet.robot.calibration import Calibration
from romannet.robot.camera import Frame, Intrinsics
from romannet.robot.config import RobotConfig
from romannet.sim.config import WorkbenchConfig, WorkspaceConfig
from romannet.sim.grippers import yaw_quaternion
from romannet.sim.shapes import Part, Shape, box_shape
from romannet.sim.workbench import Workbench

_PLATE_THICKNESS = 0.002  # m: the white plate the marker is printed on; its top is the marker's centre
_INK = 0.0001  # m: the black cells stand this far above the plate, so that neither hides the other
_MAX_PARTS = 16  # boxes PyBullet draws of one body's array of visual shapes


class SimWorld:
    """The simulated world the simulated arm and camera share."""

    def __init__(self, robot: RobotConfig, sim: WorkbenchConfig, seed: int) -> None:
        """A workbench of ``sim`` (its camera, map, physics), with the workspace and end effector of ``robot``."""
        self.base = np.array(robot.sim.base, dtype=np.float64)
        if abs(self.base[2] + robot.table_z) > 1e-9:
            raise RomannetError(f"sim.base's z ({self.base[2]} m) must be minus table_z ({robot.table_z} m): the "
                                "simulated table top is at the world's z = 0")
        x, y = robot.workspace.x, robot.workspace.y
        workspace = WorkspaceConfig(x=(x[0] + self.base[0], x[1] + self.base[0]),
                                    y=(y[0] + self.base[1], y[1] + self.base[1]))
        self.seed = seed
        self.bench = Workbench(replace(sim, workspace=workspace, gripper=robot.tool.kind), seed)
        self._marker: tuple[list[tuple[int, float]], np.ndarray] | None = None

    def to_world(self, point: np.ndarray) -> np.ndarray:
        """A base-frame point (3,) in the world frame."""
        return np.asarray(point, np.float64) + self.base

    def to_base(self, point: np.ndarray) -> np.ndarray:
        """A world point (3,) in the base frame."""
        return np.asarray(point, np.float64) - self.base

    def held_ids(self) -> tuple[int, ...]:
        """The body the end effector holds, if any."""
        held = self.bench.gripper.held
        return () if held is None else (held.body,)

    def mount_marker(self, cells: np.ndarray, size: float, offset: tuple[float, float, float]) -> None:
        """Fix an ArUco marker on the tool, facing up: ``cells`` (n, n) bool (True black, row 0 at the top as
        printed, its border included), ``size`` m a side, its centre at ``offset`` in the tool frame (see
        :class:`~romannet.robot.config.CalibrationConfig`); on a white plate with a quiet zone of one cell."""
        count = cells.shape[0]
        cell = size / count
        # Seen from above (the image's x along the world's +x, its rows down along -y), printed, not mirrored; a run
        # of black cells along a row is one box.
        runs = [Part("box", offset=((start + length / 2 - count / 2) * cell, ((count - 1) / 2 - row) * cell, 0.0),
                     half_extents=(length * cell / 2, cell / 2, _INK / 2))
                for row in range(count) for start, length in _runs(cells[row])]
        plate = box_shape("marker-plate", (count + 2) * cell, (count + 2) * cell, _PLATE_THICKNESS)
        shapes = [(plate, (1.0, 1.0, 1.0), -_PLATE_THICKNESS / 2)]
        for first in range(0, len(runs), _MAX_PARTS):
            ink = runs[first: first + _MAX_PARTS]
            shapes.append((Shape(f"marker-ink-{first}", (size, size, _INK), tuple(ink)), (0.0, 0.0, 0.0), _INK / 2))
        scene = self.bench.scene
        bodies = [(scene.add_fixture(shape, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), color, collides=False).body, rise)
                  for shape, color, rise in shapes]
        self._marker = (bodies, np.asarray(offset, np.float64))
        self.follow()

    def follow(self) -> None:
        """Move the marker (if mounted) to where the tool is now."""
        if self._marker is None:
            return
        bodies, offset = self._marker
        gripper = self.bench.gripper
        centre = gripper.tool_position() + ToolPose(0.0, 0.0, 0.0, gripper.yaw).rotation() @ offset
        turn = yaw_quaternion(gripper.yaw)
        for body, rise in bodies:
            position = centre + np.array([0.0, 0.0, rise])
            pybullet.resetBasePositionAndOrientation(body, position.tolist(), turn,
                                                     physicsClientId=self.bench.scene.client)

    def close(self) -> None:
        self.bench.close()


def _runs(row: np.ndarray) -> list[tuple[int, int]]:
    """(first column, length) of each run of True in ``row``."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], row.astype(np.int8), [0]])))
    return [(int(start), int(stop - start)) for start, stop in zip(edges[::2], edges[1::2], strict=True)]


class SimArm:
    """The arm commands on the simulated world's end effector; ``sim.protective_stop_after`` rehearses a
    protective stop."""

    def __init__(self, world: SimWorld, robot: RobotConfig) -> None:
        self.world = world
        self.stop_after = robot.sim.protective_stop_after
        self.moves = 0
        world.bench.gripper.teleport(world.to_world(np.array(robot.arm.home)), 0.0)  # it starts at home
        world.follow()

    def move(self, move: Move) -> bool:
        self.moves += 1
        if self.stop_after and self.moves >= self.stop_after:
            raise ArmStopped(f"protective stop during the linear move to {move.pose} (rehearsed: "
                             f"sim.protective_stop_after = {self.stop_after})")
        gripper = self.world.bench.gripper
        reached = gripper.move(self.world.to_world(move.pose.position), move.speed, stop_on_contact=move.guarded,
                               theta=move.pose.yaw)
        self.world.follow()
        return reached

    def grip(self) -> None:
        self.world.bench.gripper.grip()

    def release(self) -> None:
        gripper = self.world.bench.gripper
        gripper.unlock()
        gripper.open()

    def holding(self) -> bool:
        gripper = self.world.bench.gripper
        held = gripper.holding()
        if held is not None and gripper.held is None:
            gripper.lock(held)  # as the workbench does once a lifted block is held: carrying cannot shake it loose
        return held is not None

    def tool_pose(self) -> ToolPose:
        gripper = self.world.bench.gripper
        x, y, z = self.world.to_base(gripper.tool_position())
        return ToolPose(float(x), float(y), float(z), gripper.yaw)

    def close(self) -> None:
        """The world is closed by its owner."""


class SimCamera:
    """The simulated world's first camera view as an RGB-D camera backend."""

    name = "sim"

    def __init__(self, world: SimWorld, calibration: Calibration | None = None) -> None:
        self.world = world
        camera = world.bench.camera
        config = camera.config
        self.intrinsics = Intrinsics(config.width, config.height, config.fx, config.fy, config.width / 2 - 0.5,
                                     config.height / 2 - 0.5)
        #: The camera's true pose in the base frame (what a calibration should find).
        self.true_pose = camera.camera_to_world.copy()
        self.true_pose[:3, 3] = world.to_base(self.true_pose[:3, 3])
        self.camera_to_base = self.true_pose if calibration is None else calibration.camera_to_base
        self.depth_scale = 1.0 if calibration is None else calibration.depth_scale
        self._rng = np.random.default_rng([world.seed, 2])  # the depth noise, if configured

    def capture(self) -> Frame:
        """The scene once it has come to rest (the held block aside), rendered."""
        bench = self.world.bench
        bench.scene.settle(ignore=self.world.held_ids())
        self.world.follow()  # the tool may have drifted while the scene settled: the marker is fixed on it
        image = bench.camera.render(bench.scene.client, self._rng)
        return Frame(image.color, image.depth * np.float32(self.depth_scale), self.intrinsics, self.camera_to_base)

    def close(self) -> None:
        """The world is closed by its owner."""
