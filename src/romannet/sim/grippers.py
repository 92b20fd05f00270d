"""Floating end effectors: a parallel-jaw gripper like the RG2 (0.085 m opening), a suction cup and a spatula.

A gripper is a free body driven by a fixed constraint whose pivot is its tool point (the fingertips' or the
cup's lowest centre); its yaw theta turns its x axis, the jaws' closing direction, to (cos theta, sin theta).
Every motion is a bounded number of simulation steps, so nothing can hang. Between primitives the gripper is
parked out of the camera's view, carrying whatever it holds.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet

from romannet.sim.config import SUCTION_CUP_RADIUS, PhysicsConfig
from romannet.sim.scene import Scene, SceneObject

#: Where the idle gripper waits: outside the camera's view frustum.
PARK_POSITION = (1.5, 1.5, 0.5)
_REACH_TOLERANCE = 0.003  # m
_EXTRA_STEPS = 60  # most steps spent converging on a waypoint after the interpolated path
_DRIVE_FORCE = 200.0  # N, the constraint that carries the gripper
_BACK_OFF = 0.002  # m the gripper rises after a touch
_BACK_OFF_STEPS = 4  # steps to settle there
_SUCTION_REACH = 0.004  # m: the suction cup seals on a surface this close


def yaw_quaternion(theta: float) -> tuple[float, float, float, float]:
    """Quaternion (xyzw) of a rotation by ``theta`` radians about +z."""
    return (0.0, 0.0, math.sin(theta / 2), math.cos(theta / 2))


class FloatingGripper:
    """Shared motion of the floating end effectors; subclasses build the body and grip / release."""

    #: Tool point in the body frame (m): the body origin is the palm centre, the tool point below it.
    tool_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: Height (m) of the tool point above the table while pushing; None: the workbench's default (fingertips).
    push_height: float | None = None

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self.client = scene.client
        self.physics: PhysicsConfig = scene.physics
        self.body = self._build()
        self.held: SceneObject | None = None
        self._lock: int | None = None
        self._held_offset: tuple | None = None  # pose of the held object in the gripper's body frame
        self._gripped_yaw = 0.0  # rad: the held object's yaw when it was locked
        self._target = np.array(PARK_POSITION, float)
        self._yaw = 0.0
        self._drive = pybullet.createConstraint(
            self.body, -1, -1, -1, pybullet.JOINT_FIXED, (0, 0, 0), self.tool_offset, PARK_POSITION,
            physicsClientId=self.client,
        )
        self.teleport(PARK_POSITION, 0.0)

    # -- to be provided by each gripper ----------------------------------------------------------------------

    def _build(self) -> int:
        raise NotImplementedError

    def prepare_pick(self) -> None:
        """Get ready to grasp (open the jaws); called while parked with nothing held."""

    def grip(self) -> None:
        """Grasp whatever is at the tool point."""
        raise NotImplementedError

    def holding(self) -> SceneObject | None:
        """The block this gripper holds right now, judged physically."""
        raise NotImplementedError

    def open(self) -> None:
        """Let go: open the jaws or stop the suction."""
        raise NotImplementedError

    def close_empty(self) -> None:
        """Close the jaws for pushing, while parked (nothing to do for a suction cup)."""

    # -- motion -----------------------------------------------------------------------------------------------

    def tool_position(self) -> np.ndarray:
        """Current position (3,) of the tool point in metres."""
        position, orientation = pybullet.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        rotation = np.array(pybullet.getMatrixFromQuaternion(orientation)).reshape(3, 3)
        return np.array(position) + rotation @ np.array(self.tool_offset)

    @property
    def yaw(self) -> float:
        """The yaw (rad) the gripper is driven to."""
        return self._yaw

    def teleport(self, position: tuple[float, float, float] | np.ndarray, theta: float) -> None:
        """Jump the tool point to ``position`` with yaw ``theta``, with the held block (only through free space)."""
        orientation = yaw_quaternion(theta)
        rotation = np.array(pybullet.getMatrixFromQuaternion(orientation)).reshape(3, 3)
        base = np.asarray(position, float) - rotation @ np.array(self.tool_offset)
        c = self.client
        pybullet.resetBasePositionAndOrientation(self.body, base.tolist(), orientation, physicsClientId=c)
        pybullet.resetBaseVelocity(self.body, (0, 0, 0), (0, 0, 0), physicsClientId=c)
        if self.held is not None and self._held_offset is not None:
            held_position, held_orientation = pybullet.multiplyTransforms(
                base.tolist(), orientation, *self._held_offset
            )
            pybullet.resetBasePositionAndOrientation(self.held.body, held_position, held_orientation, physicsClientId=c)
            pybullet.resetBaseVelocity(self.held.body, (0, 0, 0), (0, 0, 0), physicsClientId=c)
        self._target, self._yaw = np.asarray(position, float), theta
        self._drive_to(self._target)

    def park(self) -> None:
        """Move out of the camera's view (teleport), keeping the held block; with a block joined to others (a
        rope's bead), which cannot be teleported alone, stay where it is instead."""
        if self.held is not None and self.scene.is_joined(self.held):
            return
        self.teleport(PARK_POSITION, 0.0)

    def move(
        self, target: tuple[float, float, float] | np.ndarray, speed: float, stop_on_contact: bool = False,
        theta: float | None = None,
    ) -> bool:
        """Drive the tool point in a straight line to ``target`` at ``speed`` m/s, turning on the way to yaw
        ``theta`` (rad; None: keep the yaw).

        With ``stop_on_contact`` the motion halts where the gripper (or the block it holds) first touches
        something, backing off 2 mm so that it rests on what it met instead of pressing into it (a finger
        landing on a block stays on its top). Returns whether the target was reached.
        """
        start = self._target.copy()
        goal = np.asarray(target, float)
        step_length = speed * self.physics.timestep
        count = max(1, math.ceil(np.linalg.norm(goal - start) / step_length))
        start_yaw = self._yaw
        turn = 0.0 if theta is None else (theta - start_yaw + math.pi) % (2 * math.pi) - math.pi  # the short way
        for k in range(1, count + 1):
            self._target = start + (goal - start) * (k / count)
            self._yaw = start_yaw + turn * (k / count)
            self._drive_to(self._target)
            self.scene.step()
            if stop_on_contact and self.touching():
                self._target = self.tool_position() + np.array([0.0, 0.0, _BACK_OFF])
                self._drive_to(self._target)
                self.scene.step(_BACK_OFF_STEPS)
                return False
        for _ in range(_EXTRA_STEPS):
            if np.linalg.norm(self.tool_position() - goal) < _REACH_TOLERANCE:
                return True
            self.scene.step()
        return bool(np.linalg.norm(self.tool_position() - goal) < _REACH_TOLERANCE)

    def touching(self) -> bool:
        """Whether the gripper, or the block it holds, touches anything else."""
        c = self.client
        held = self.held.body if self.held is not None else None
        for contact in pybullet.getContactPoints(bodyA=self.body, physicsClientId=c):
            if contact[2] != held:
                return True
        if held is not None:
            return any(
                contact[2] != self.body for contact in pybullet.getContactPoints(bodyA=held, physicsClientId=c)
            )
        return False

    # -- holding ------------------------------------------------------------------------------------------------

    def lock(self, obj: SceneObject) -> None:
        """Fix ``obj`` to the gripper as it is now held, so carrying and parking cannot shake it loose."""
        if self.held is obj:
            return
        c = self.client
        base_position, base_orientation = pybullet.getBasePositionAndOrientation(self.body, physicsClientId=c)
        obj_position, obj_orientation = pybullet.getBasePositionAndOrientation(obj.body, physicsClientId=c)
        inverse = pybullet.invertTransform(base_position, base_orientation)
        offset = pybullet.multiplyTransforms(*inverse, obj_position, obj_orientation)
        self._lock = pybullet.createConstraint(
            self.body, -1, obj.body, -1, pybullet.JOINT_FIXED, (0, 0, 0), offset[0], (0, 0, 0), offset[1],
            physicsClientId=c,
        )
        pybullet.changeConstraint(self._lock, maxForce=100.0, physicsClientId=c)
        self.held, self._held_offset = obj, offset
        self._gripped_yaw = float(pybullet.getEulerFromQuaternion(obj_orientation)[2])

    def unlock(self) -> SceneObject | None:
        """Undo :meth:`lock`; returns the block that was held."""
        held = self.held
        if self._lock is not None:
            pybullet.removeConstraint(self._lock, physicsClientId=self.client)
        self.held, self._lock, self._held_offset = None, None, None
        return held

    def held_offset(self) -> tuple[np.ndarray, float]:
        """Where the held block sits in the gripper's frame: its origin's (x, y) offset (m) from the tool point
        and its yaw (rad) relative to the gripper's."""
        if self._held_offset is None:
            raise ValueError("the gripper holds nothing")
        position, orientation = self._held_offset
        yaw = pybullet.getEulerFromQuaternion(orientation)[2]
        return np.array(position[:2]) - np.array(self.tool_offset[:2]), float(yaw)

    def gripped_yaw(self) -> float:
        """The held block's yaw (rad, world frame) as it was gripped, before parking turned the gripper back to
        yaw 0 with it."""
        if self._held_offset is None:
            raise ValueError("the gripper holds nothing")
        return self._gripped_yaw

    def held_drop(self) -> float:
        """How far (m) the held block reaches below the tool point (0 if it does not)."""
        if self.held is None:
            return 0.0
        low, _ = self.scene.bounds(self.held)
        return max(0.0, float(self.tool_position()[2] - low[2]))

    def _drive_to(self, position: np.ndarray) -> None:
        pybullet.changeConstraint(
            self._drive, position.tolist(), jointChildFrameOrientation=yaw_quaternion(self._yaw),
            maxForce=_DRIVE_FORCE, physicsClientId=self.client,
        )


class ParallelJawGripper(FloatingGripper):
    """Two fingers on prismatic joints along the gripper's x axis; 0.085 m maximum opening, like the RG2."""

    max_opening = 0.085
    finger_size = (0.01, 0.02, 0.05)  # thickness (along x), width, length (m)
    grip_force = 40.0  # N per finger
    finger_speed = 0.5  # m/s
    tool_offset = (0.0, 0.0, -0.06)  # fingertips: palm half height 0.01 + finger length 0.05 below the palm

    def _build(self) -> int:
        c = self.client
        thickness, width, length = self.finger_size
        palm_half = (self.max_opening / 2 + thickness, 0.015, 0.01)
        finger_half = (thickness / 2, width / 2, length / 2)
        palm_collision = pybullet.createCollisionShape(pybullet.GEOM_BOX, halfExtents=palm_half, physicsClientId=c)
        palm_visual = pybullet.createVisualShape(
            pybullet.GEOM_BOX, halfExtents=palm_half, rgbaColor=(0.2, 0.2, 0.2, 1), physicsClientId=c
        )
        finger_collision = pybullet.createCollisionShape(
            pybullet.GEOM_BOX, halfExtents=finger_half, physicsClientId=c
        )
        finger_visual = pybullet.createVisualShape(
            pybullet.GEOM_BOX, halfExtents=finger_half, rgbaColor=(0.6, 0.6, 0.6, 1), physicsClientId=c
        )
        finger_x = self.max_opening / 2 + thickness / 2
        finger_z = -palm_half[2] - length / 2
        body = pybullet.createMultiBody(
            baseMass=0.3,
            baseCollisionShapeIndex=palm_collision,
            baseVisualShapeIndex=palm_visual,
            basePosition=PARK_POSITION,
            linkMasses=[0.05, 0.05],
            linkCollisionShapeIndices=[finger_collision, finger_collision],
            linkVisualShapeIndices=[finger_visual, finger_visual],
            linkPositions=[(-finger_x, 0, finger_z), (finger_x, 0, finger_z)],
            linkOrientations=[(0, 0, 0, 1)] * 2,
            linkInertialFramePositions=[(0, 0, 0)] * 2,
            linkInertialFrameOrientations=[(0, 0, 0, 1)] * 2,
            linkParentIndices=[0, 0],
            linkJointTypes=[pybullet.JOINT_PRISMATIC] * 2,
            # A positive joint position moves each finger towards the other.
            linkJointAxis=[(1, 0, 0), (-1, 0, 0)],
            physicsClientId=c,
        )
        for link in (-1, 0, 1):
            pybullet.changeDynamics(body, link, lateralFriction=1.0, spinningFriction=0.002, physicsClientId=c)
        return body

    def opening(self) -> float:
        """Distance (m) between the inner faces of the fingers."""
        closed = sum(pybullet.getJointState(self.body, j, physicsClientId=self.client)[0] for j in (0, 1))
        return self.max_opening - closed

    def _drive_fingers(self, joint_position: float, steps: int) -> None:
        for joint in (0, 1):
            pybullet.setJointMotorControl2(
                self.body, joint, pybullet.POSITION_CONTROL, targetPosition=joint_position,
                force=self.grip_force, maxVelocity=self.finger_speed, physicsClientId=self.client,
            )
        previous = self.opening()
        for step in range(steps):
            self.scene.step()
            if step % 4 == 3:
                current = self.opening()
                if abs(current - previous) < 1e-4:
                    return
                previous = current

    def _set_fingers(self, joint_position: float) -> None:
        """Put both fingers at ``joint_position`` at once; only while parked with nothing in the hand."""
        for joint in (0, 1):
            pybullet.resetJointState(self.body, joint, joint_position, physicsClientId=self.client)
            pybullet.setJointMotorControl2(
                self.body, joint, pybullet.POSITION_CONTROL, targetPosition=joint_position,
                force=self.grip_force, maxVelocity=self.finger_speed, physicsClientId=self.client,
            )

    def prepare_pick(self) -> None:
        self._set_fingers(0.0)

    def open(self) -> None:
        self._drive_fingers(0.0, steps=30)

    def grip(self) -> None:
        self._drive_fingers(self.max_opening / 2, steps=60)

    def close_empty(self) -> None:
        self._set_fingers(self.max_opening / 2)

    def holding(self) -> SceneObject | None:
        """A block is held when both fingers touch it and they are not closed on nothing."""
        if self.opening() < 0.002:
            return None
        c = self.client
        touched = [
            {contact[2] for contact in pybullet.getContactPoints(bodyA=self.body, linkIndexA=finger, physicsClientId=c)}
            for finger in (0, 1)
        ]
        for body in sorted(touched[0] & touched[1]):
            obj = self.scene.object_of(body)
            if obj is not None:
                return obj
        return None


class SuctionCup(FloatingGripper):
    """A suction cup: it holds the block its tip touches (a fixed constraint), the way Ravens models suction.

    The cup is a cylinder of ``radius``; a ``tip_radius`` below it puts a thinner tip, ``tip_length`` long, under
    the cup (Ravens's suction tip), which then comes down on objects first.
    """

    radius = SUCTION_CUP_RADIUS
    length = 0.06  # m: the cup's
    tip_length = 0.028  # m: a thinner tip's (Ravens's)

    def __init__(self, scene: Scene, tip_radius: float = SUCTION_CUP_RADIUS) -> None:
        self.tip_radius = tip_radius
        self.below_cup = self.tip_length if tip_radius < self.radius else 0.0  # m of tip under the cup's face
        self.tool_offset = (0.0, 0.0, -self.length / 2 - self.below_cup)
        super().__init__(scene)

    def _build(self) -> int:
        c = self.client
        if self.below_cup == 0.0:
            collision = pybullet.createCollisionShape(
                pybullet.GEOM_CYLINDER, radius=self.radius, height=self.length, physicsClientId=c
            )
            visual = pybullet.createVisualShape(
                pybullet.GEOM_CYLINDER, radius=self.radius, length=self.length, physicsClientId=c
            )
        else:
            radii, lengths = [self.radius, self.tip_radius], [self.length, self.below_cup]
            centres = [(0.0, 0.0, 0.0), (0.0, 0.0, -(self.length + self.below_cup) / 2)]
            collision = pybullet.createCollisionShapeArray(
                [pybullet.GEOM_CYLINDER] * 2, radii=radii, lengths=lengths, collisionFramePositions=centres,
                physicsClientId=c,
            )
            visual = pybullet.createVisualShapeArray(
                [pybullet.GEOM_CYLINDER] * 2, radii=radii, lengths=lengths, visualFramePositions=centres,
                physicsClientId=c,
            )
        body = pybullet.createMultiBody(0.2, collision, visual, PARK_POSITION, physicsClientId=c)
        pybullet.changeVisualShape(body, -1, rgbaColor=(0.2, 0.2, 0.2, 1), physicsClientId=c)
        pybullet.changeDynamics(body, -1, lateralFriction=1.0, physicsClientId=c)
        return body

    def grip(self) -> None:
        """Hold the block just under the cup's face (within the 2 mm the descent backs off after a touch); of
        several (small ones side by side: a rope's beads), the one whose centre is nearest the cup's axis."""
        tip = self.tool_position()
        c = self.client
        under = [
            obj for obj in self.scene.objects
            if any(point[5][2] < tip[2] + 0.005  # on the cup's face, not its side
                   for point in pybullet.getClosestPoints(self.body, obj.body, _SUCTION_REACH, physicsClientId=c))
        ]
        if under:
            self.lock(min(under, key=lambda obj: float(np.linalg.norm(self.scene.pose(obj)[0][:2] - tip[:2]))))

    def holding(self) -> SceneObject | None:
        return self.held

    def open(self) -> None:
        self.unlock()


class Spatula(FloatingGripper):
    """Ravens's spatula: a thin flat blade, its edge across the push direction (the gripper's x axis), held
    upright on a shaft. It only pushes: it sweeps small objects along just above the table and never holds."""

    blade_size = (0.004, 0.10, 0.03)  # thickness along the push, width across it, height (m)
    shaft_size = (0.01, 0.01, 0.08)  # m, on top of the blade
    tool_offset = (0.0, 0.0, -0.015)  # the middle of the blade's lower edge: half the blade's height below it
    #: m: the edge's target; it lags 2.5 mm behind on the way down, so it slides about 3.5 mm above the table:
    #: under the middle of a 1 cm cube, clear of the table.
    push_height = 0.001

    def _build(self) -> int:
        c = self.client
        blade_half = tuple(v / 2 for v in self.blade_size)
        shaft_half = tuple(v / 2 for v in self.shaft_size)
        shaft_offset = (0.0, 0.0, blade_half[2] + shaft_half[2])
        collision = pybullet.createCollisionShapeArray(
            [pybullet.GEOM_BOX] * 2, halfExtents=[blade_half, shaft_half],
            collisionFramePositions=[(0, 0, 0), shaft_offset], physicsClientId=c,
        )
        visual = pybullet.createVisualShapeArray(
            [pybullet.GEOM_BOX] * 2, halfExtents=[blade_half, shaft_half],
            visualFramePositions=[(0, 0, 0), shaft_offset], physicsClientId=c,
        )
        body = pybullet.createMultiBody(0.2, collision, visual, PARK_POSITION, physicsClientId=c)
        pybullet.changeVisualShape(body, -1, rgbaColor=(0.6, 0.6, 0.6, 1), physicsClientId=c)
        pybullet.changeDynamics(body, -1, lateralFriction=0.5, physicsClientId=c)
        return body

    def touching(self) -> bool:
        """Whether the blade touches something: contacts at no distance only, as it comes down to within
        PyBullet's contact margin of the table (contact points a few millimetres apart) without touching it."""
        contacts = pybullet.getContactPoints(bodyA=self.body, physicsClientId=self.client)
        return any(contact[8] <= 0.0 for contact in contacts)

    def grip(self) -> None:
        """A spatula grasps nothing."""

    def holding(self) -> SceneObject | None:
        return None

    def open(self) -> None:
        """Nothing to let go."""
