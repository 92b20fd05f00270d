"""The PyBullet scene: a table, the workspace on it, and the blocks; spawning, dropping, settling, queries.

World frame: x and y in the table plane, z up, the table top at z = 0, metres; the workspace is a rectangle of
it (the paper's centred at the origin). Blocks move; fixtures (a task's goal markers, stands, bowls) are static
and never picked. PyBullet runs in DIRECT mode (no display) unless ``physics.gui`` opens its viewer; the same seed
and the same calls give the same scene.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet

from romannet.errors import RomannetError
from romannet.sim.config import PhysicsConfig, WorkspaceConfig
from romannet.sim.shapes import PALETTE, SHAPE_NAMES, SHAPES, Shape, flat_shaded_mesh

_TABLE_MARGIN = 0.276  # the table reaches this far beyond the workspace (the paper's: a 1 m x 1 m slab)
_TABLE_COLOR = (0.30, 0.30, 0.32, 1.0)
_DROP_HEIGHT = 0.15  # lowest point of a dropped object above the table (m)
_DROP_MARGIN = 0.1  # dropped objects land inside the workspace shrunk by this much a side (m)
_SCATTER_MARGIN = 0.05  # scattered blocks have their centres inside the workspace shrunk by this much a side (m)
_SCATTER_TRIES = 1000  # random positions tried per block before the scatter is called impossible
_STACK_GAP = 0.015  # vertical tolerance (m) between a block's bottom and the top of what it rests on
_STACK_OVERLAP = 0.01  # least xy overlap (m, both axes) of a block and what it rests on

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class SceneObject:
    """A block in the scene: its PyBullet body id, shape and colour (RGB in [0, 1])."""

    body: int
    shape: Shape
    color: tuple[float, float, float]


@dataclass(frozen=True)
class StackHeight:
    """Height of the tallest stack: blocks in it and the height of its top above the table (m)."""

    blocks: int
    metres: float


def connect(gui: bool) -> int:
    """A PyBullet client: headless, or with PyBullet's viewer (``gui``), refused in one line where no display is
    found, before PyBullet tries one (without a display its GUI may abort the process instead of failing)."""
    if not gui:
        return pybullet.connect(pybullet.DIRECT)
    if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
        raise RomannetError("--gui: no display found (DISPLAY is not set); run without --gui, or under Xvfb")
    client = pybullet.connect(pybullet.GUI)
    if client < 0:  # the display refused the window, or this process already has PyBullet's one viewer open
        raise RomannetError(f"--gui: PyBullet's viewer did not open on display {os.environ.get('DISPLAY')!r}; "
                            "run without --gui")
    return client


def _orientation_and_lowest(shape: Shape, rpy: Vec3) -> tuple[tuple[float, ...], float]:
    """The quaternion (xyzw) of ``rpy`` (rad), and the height (m) of ``shape``'s lowest point below its origin
    turned so."""
    orientation = pybullet.getQuaternionFromEuler(rpy)
    rotation = np.array(pybullet.getMatrixFromQuaternion(orientation)).reshape(3, 3)
    return orientation, float((shape.points @ rotation.T)[:, 2].min())


class Scene:
    """The table, the workspace, the blocks and the fixtures of one PyBullet physics client."""

    def __init__(self, physics: PhysicsConfig, workspace: WorkspaceConfig | None = None) -> None:
        self.physics = physics
        self.workspace = workspace or WorkspaceConfig()
        self.client = connect(physics.gui)
        self.objects: list[SceneObject] = []
        self.fixtures: list[SceneObject] = []
        self.removed: list[SceneObject] = []
        self._shape_cache: dict[str, tuple[int, int]] = {}
        self.reset()

    # -- life cycle ---------------------------------------------------------------------------------------

    def reset(self) -> None:
        """Empty the world and build the table again."""
        c = self.client
        pybullet.resetSimulation(physicsClientId=c)
        pybullet.setGravity(0, 0, -9.81, physicsClientId=c)
        pybullet.setPhysicsEngineParameter(
            fixedTimeStep=self.physics.timestep,
            numSolverIterations=self.physics.solver_iterations,
            deterministicOverlappingPairs=1,
            physicsClientId=c,
        )
        self.objects, self.fixtures, self.removed, self._shape_cache = [], [], [], {}
        self._joined: set[int] = set()  # bodies joined to another by :meth:`join` (a rope's beads)
        (cx, cy), (hx, hy) = self.workspace.center, self.workspace.half_extents
        table_half = (hx + _TABLE_MARGIN, hy + _TABLE_MARGIN, 0.02)
        table_collision = pybullet.createCollisionShape(pybullet.GEOM_BOX, halfExtents=table_half, physicsClientId=c)
        # The table's visual top sits 0.2 mm under the workspace square so the square is what the camera sees.
        table_visual = pybullet.createVisualShape(
            pybullet.GEOM_BOX,
            halfExtents=table_half,
            visualFramePosition=(0, 0, -0.0002),
            rgbaColor=_TABLE_COLOR,
            physicsClientId=c,
        )
        self.table = pybullet.createMultiBody(0, table_collision, table_visual, (cx, cy, -0.02), physicsClientId=c)
        marker = pybullet.createVisualShape(
            pybullet.GEOM_BOX,
            halfExtents=(hx, hy, 0.0001),
            rgbaColor=(*self.workspace.color, 1.0),
            physicsClientId=c,
        )
        pybullet.createMultiBody(0, -1, marker, (cx, cy, -0.0001), physicsClientId=c)
        pybullet.changeDynamics(self.table, -1, lateralFriction=0.5, physicsClientId=c)

    def close(self) -> None:
        """Disconnect the physics client."""
        if pybullet.isConnected(self.client):
            pybullet.disconnect(self.client)

    # -- objects --------------------------------------------------------------------------------------------

    def spawn(
        self, shape: str | Shape, position: Vec3, rpy: Vec3 = (0.0, 0.0, 0.0), color: Vec3 | None = None
    ) -> SceneObject:
        """Add a block (a shape name of ``SHAPES`` or a task's own shape); ``position`` is (x, y, height of its
        lowest point above the table) in metres, ``rpy`` radians applied to the canonical pose."""
        shape = SHAPES[shape] if isinstance(shape, str) else shape
        rgb = color if color is not None else PALETTE[len(self.objects) % len(PALETTE)]
        return self._add(shape, position, rpy, rgb, fixture=False)

    def add_fixture(self, shape: Shape, position: Vec3, rpy: Vec3, color: Vec3, collides: bool = True) -> SceneObject:
        """Add a static body (mass 0) that blocks collide with but no gripper picks; placed as :meth:`spawn`.
        ``collides=False``: a mark drawn on the table (a goal zone), seen by the cameras, touched by nothing."""
        fixture = self._add(shape, position, rpy, color, fixture=True)
        if not collides:
            pybullet.setCollisionFilterGroupMask(fixture.body, -1, 0, 0, physicsClientId=self.client)
        return fixture

    def move(self, obj: SceneObject, position: Vec3, rpy: Vec3 = (0.0, 0.0, 0.0)) -> None:
        """Put a block at rest at a new pose, as :meth:`spawn` places one: ``position`` (x, y, height of its lowest
        point above the table) in metres, ``rpy`` radians."""
        orientation, lowest = _orientation_and_lowest(obj.shape, rpy)
        c = self.client
        pybullet.resetBasePositionAndOrientation(obj.body, (position[0], position[1], position[2] - lowest),
                                                 orientation, physicsClientId=c)
        pybullet.resetBaseVelocity(obj.body, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), physicsClientId=c)

    def _add(self, shape: Shape, position: Vec3, rpy: Vec3, rgb: Vec3, fixture: bool) -> SceneObject:
        c = self.client
        orientation, lowest = _orientation_and_lowest(shape, rpy)
        collision, visual = self._shape_ids(shape)
        body = pybullet.createMultiBody(
            0.0 if fixture else shape.mass,
            collision,
            visual,
            (position[0], position[1], position[2] - lowest),
            orientation,
            physicsClientId=c,
        )
        pybullet.changeVisualShape(body, -1, rgbaColor=(*rgb, 1.0), physicsClientId=c)
        obj = SceneObject(body=body, shape=shape, color=tuple(rgb))
        if fixture:
            pybullet.changeDynamics(body, -1, lateralFriction=0.5, physicsClientId=c)
            self.fixtures.append(obj)
        else:
            pybullet.changeDynamics(
                body, -1, lateralFriction=0.5, spinningFriction=0.003, rollingFriction=0.003, physicsClientId=c
            )
            self.objects.append(obj)
        return obj

    @property
    def drop_region(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """Where random drops land by default: (low (x, y), high (x, y)) of the workspace shrunk by 0.1 m a side
        (metres)."""
        return self.workspace.inner(_DROP_MARGIN)

    def drop_random(
        self, count: int, rng: np.random.Generator, shapes: tuple[str, ...] = SHAPE_NAMES,
        region: tuple[tuple[float, float], tuple[float, float]] | None = None,
    ) -> list[SceneObject]:
        """Drop ``count`` blocks of random shape (from ``shapes``), colour and orientation from 0.15 m at random
        x, y inside ``region`` ((low x, y), (high x, y) in metres; default: ``drop_region``), one after the
        other, and let them settle."""
        low, high = self.drop_region if region is None else region
        dropped = []
        for _ in range(count):
            shape = shapes[int(rng.integers(len(shapes)))]
            color = PALETTE[int(rng.integers(len(PALETTE)))]
            x, y = rng.uniform(low, high)
            rpy = tuple(rng.uniform(0.0, 2 * np.pi, size=3))
            dropped.append(self.spawn(shape, (float(x), float(y), _DROP_HEIGHT), rpy, color))
            self.settle(max_steps=self.physics.max_settle_steps // 4)
        self.settle()
        return dropped

    def scatter(self, count: int, rng: np.random.Generator, shape_name: str) -> list[SceneObject]:
        """Place ``count`` blocks of ``shape_name`` upright on the table at random x, y (centres inside the
        workspace shrunk by 0.05 m a side) and random yaw, no two closer than their footprint's diagonal, so
        they rest apart from the start and need no settling (the block-stacking start: cubes placed at random).

        Raises RomannetError when ``count`` blocks do not fit.
        """
        shape = SHAPES[shape_name]
        spacing = float(np.hypot(*shape.size[:2]))
        low, high = self.workspace.inner(_SCATTER_MARGIN)
        centres: list[np.ndarray] = []
        placed = []
        for _ in range(count):
            for _ in range(_SCATTER_TRIES):
                centre = rng.uniform(low, high)
                if all(np.linalg.norm(centre - other) >= spacing for other in centres):
                    break
            else:
                raise RomannetError(f"scatter: {count} blocks of {shape_name} do not fit apart in the workspace")
            centres.append(centre)
            yaw = float(rng.uniform(0.0, 2 * np.pi))
            color = PALETTE[int(rng.integers(len(PALETTE)))]
            placed.append(self.spawn(shape_name, (float(centre[0]), float(centre[1]), 0.0), (0.0, 0.0, yaw), color))
        self.settle()
        return placed

    def remove(self, obj: SceneObject, record: bool = True) -> None:
        """Take a block out of the scene (a picked object in the clutter tasks); ``record`` lists it in
        ``removed``, as a block that left through the task rather than fell out of it."""
        pybullet.removeBody(obj.body, physicsClientId=self.client)
        self.objects.remove(obj)
        if record:
            self.removed.append(obj)

    def join(self, a: SceneObject, b: SceneObject, pivot: Vec3, max_force: float) -> int:
        """Join ``a`` and ``b`` by a point-to-point constraint at ``pivot`` (world frame, m; the bodies as they
        are now), pulling with at most ``max_force`` N; they still collide, which keeps them from folding onto
        each other. Returns the constraint id."""
        c = self.client
        frames = []
        for obj in (a, b):
            position, orientation = pybullet.getBasePositionAndOrientation(obj.body, physicsClientId=c)
            inverse = pybullet.invertTransform(position, orientation)
            frames.append(pybullet.multiplyTransforms(*inverse, pivot, (0, 0, 0, 1))[0])
        joint = pybullet.createConstraint(a.body, -1, b.body, -1, pybullet.JOINT_POINT2POINT, (0, 0, 0),
                                          frames[0], frames[1], physicsClientId=c)
        pybullet.changeConstraint(joint, maxForce=max_force, physicsClientId=c)
        self._joined.update((a.body, b.body))
        return joint

    def is_joined(self, obj: SceneObject) -> bool:
        """Whether ``obj`` is joined to another object (see :meth:`join`): it cannot be teleported alone."""
        return obj.body in self._joined

    def object_of(self, body: int) -> SceneObject | None:
        """The scene object with PyBullet body id ``body``, if it is one."""
        return next((obj for obj in self.objects if obj.body == body), None)

    # -- stepping -------------------------------------------------------------------------------------------

    def step(self, steps: int = 1) -> None:
        """Advance the physics by ``steps`` fixed time steps."""
        for _ in range(steps):
            pybullet.stepSimulation(physicsClientId=self.client)

    def settle(self, max_steps: int | None = None, ignore: tuple[int, ...] = ()) -> int:
        """Step until every block (but those in ``ignore``) is still, at most ``max_steps``; returns steps."""
        limit = self.physics.max_settle_steps if max_steps is None else max_steps
        for steps in range(1, limit + 1):
            self.step()
            if steps % 4 == 0 and self.is_still(ignore):
                return steps
        return limit

    def is_still(self, ignore: tuple[int, ...] = ()) -> bool:
        """Whether every block moves slower than the configured still speeds (and spins slower, with
        ``check_spin``)."""
        for obj in self.objects:
            if obj.body in ignore:
                continue
            linear, angular = pybullet.getBaseVelocity(obj.body, physicsClientId=self.client)
            if np.linalg.norm(linear) > self.physics.still_linear_speed:
                return False
            if self.physics.check_spin and np.linalg.norm(angular) > self.physics.still_angular_speed:
                return False
        return True

    # -- queries --------------------------------------------------------------------------------------------

    def pose(self, obj: SceneObject) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) metres of the body origin (its canonical AABB centre) and quaternion (4,) xyzw."""
        position, orientation = pybullet.getBasePositionAndOrientation(obj.body, physicsClientId=self.client)
        return np.array(position), np.array(orientation)

    def bounds(self, obj: SceneObject) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds (lower (3,), upper (3,)) in metres from the shape's hull points (tight)."""
        position, orientation = self.pose(obj)
        rotation = np.array(pybullet.getMatrixFromQuaternion(orientation)).reshape(3, 3)
        points = obj.shape.points @ rotation.T + position
        return points.min(axis=0), points.max(axis=0)

    def in_workspace(self, obj: SceneObject) -> bool:
        """Whether the block's origin lies over the workspace and it has not fallen off the table."""
        position, _ = self.pose(obj)
        return bool(self.workspace.contains(position[0], position[1]) and position[2] > -0.05)

    def objects_in_workspace(self, exclude: tuple[int, ...] = ()) -> list[SceneObject]:
        """Blocks over the workspace, but those whose body ids are in ``exclude`` (a held block)."""
        return [obj for obj in self.objects if obj.body not in exclude and self.in_workspace(obj)]

    def stack_height(self, exclude: tuple[int, ...] = ()) -> StackHeight:
        """The tallest stack of blocks in the workspace (a held block, in ``exclude``, does not count).

        A block rests on another when its bottom is within 1.5 cm of the other's top and their footprints
        overlap by at least 1 cm along x and y; a block on the table is a stack of 1. Blocks: the longest such
        chain; metres: the top of the highest block ending a longest chain.
        """
        return self.tallest_stack(exclude)[0]

    def tallest_stack(self, exclude: tuple[int, ...] = ()) -> tuple[StackHeight, SceneObject | None]:
        """:meth:`stack_height` and the block on top of that stack (None on an empty workspace)."""
        objects = sorted(
            ((obj, *self.bounds(obj)) for obj in self.objects_in_workspace(exclude)), key=lambda b: b[1][2]
        )
        levels: list[int] = []
        for index, (_, low, high) in enumerate(objects):
            below = [
                levels[k]
                for k, (_, other_low, other_high) in enumerate(objects[:index])
                if abs(low[2] - other_high[2]) < _STACK_GAP
                and min(high[0], other_high[0]) - max(low[0], other_low[0]) > _STACK_OVERLAP
                and min(high[1], other_high[1]) - max(low[1], other_low[1]) > _STACK_OVERLAP
            ]
            levels.append(1 + max(below, default=0))
        if not levels:
            return StackHeight(0, 0.0), None
        blocks = max(levels)
        top = max(
            (entry for entry, level in zip(objects, levels, strict=True) if level == blocks),
            key=lambda entry: (entry[2][2], -float(np.hypot(entry[2][0] + entry[1][0], entry[2][1] + entry[1][1]))),
        )
        return StackHeight(blocks, float(top[2][2])), top[0]

    def describe(self) -> list[dict[str, Any]]:
        """Every block's shape, colour and pose (position m, quaternion xyzw, rpy radians) for scene.json."""
        described = []
        for obj in self.objects:
            position, orientation = self.pose(obj)
            described.append(
                {
                    "body": obj.body,
                    "shape": obj.shape.name,
                    "color": list(obj.color),
                    "position": position.round(6).tolist(),
                    "quaternion_xyzw": np.round(orientation, 6).tolist(),
                    "rpy": np.round(pybullet.getEulerFromQuaternion(orientation), 6).tolist(),
                    "in_workspace": self.in_workspace(obj),
                }
            )
        return described

    # -- internals ------------------------------------------------------------------------------------------

    def _shape_ids(self, shape: Shape) -> tuple[int, int]:
        """Collision and visual shape ids of ``shape`` in this client, created once per reset."""
        if shape.name in self._shape_cache:
            return self._shape_cache[shape.name]
        c = self.client
        if len(shape.parts) > 1:  # a compound of boxes (the arch; a task's bowl or stand)
            extents = [part.half_extents for part in shape.parts]
            offsets = [part.offset for part in shape.parts]
            count = len(shape.parts)
            # Orientations for turned parts only: the arch keeps the calls its behaviour was measured with.
            turned = any(part.yaw for part in shape.parts)
            turns = [pybullet.getQuaternionFromEuler((0.0, 0.0, part.yaw)) for part in shape.parts]
            collision = pybullet.createCollisionShapeArray(
                [pybullet.GEOM_BOX] * count, halfExtents=extents, collisionFramePositions=offsets,
                **({"collisionFrameOrientations": turns} if turned else {}), physicsClientId=c,
            )
            visual = pybullet.createVisualShapeArray(
                [pybullet.GEOM_BOX] * count, halfExtents=extents, visualFramePositions=offsets,
                **({"visualFrameOrientations": turns} if turned else {}), physicsClientId=c,
            )
        else:
            part = shape.parts[0]
            if part.kind == "box":
                collision = pybullet.createCollisionShape(
                    pybullet.GEOM_BOX, halfExtents=part.half_extents, physicsClientId=c
                )
                visual = pybullet.createVisualShape(
                    pybullet.GEOM_BOX, halfExtents=part.half_extents, physicsClientId=c
                )
            elif part.kind == "cylinder":
                collision = pybullet.createCollisionShape(
                    pybullet.GEOM_CYLINDER, radius=part.radius, height=part.length, physicsClientId=c
                )
                visual = pybullet.createVisualShape(
                    pybullet.GEOM_CYLINDER, radius=part.radius, length=part.length, physicsClientId=c
                )
            else:
                vertices = np.array(part.vertices)
                collision = pybullet.createCollisionShape(
                    pybullet.GEOM_MESH, vertices=vertices.tolist(), physicsClientId=c
                )
                positions, normals, indices = flat_shaded_mesh(vertices)
                visual = pybullet.createVisualShape(
                    pybullet.GEOM_MESH,
                    vertices=positions.tolist(),
                    normals=normals.tolist(),
                    indices=indices.tolist(),
                    physicsClientId=c,
                )
        if shape.ball_radius > 0:
            visual = pybullet.createVisualShape(pybullet.GEOM_SPHERE, radius=shape.ball_radius, physicsClientId=c)
        self._shape_cache[shape.name] = (collision, visual)
        return collision, visual
