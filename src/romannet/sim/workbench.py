"""The simulated workbench: scene + camera + height maps + gripper, and the paper's three motion primitives.

- ``push(x, y, theta)``: the closed gripper goes down at (x, y) until its fingertips are 1 cm above the table or
  touch something, then moves 0.10 m along theta. Success: the height map changed (VPG's change detection:
  more than 300 cells changed by 0.01-0.3 m at 0.002 m / cell, the same area at other resolutions).
- ``pick(x, y, theta)``: top-down, jaws across theta; the fingertips go 0.03 m below the surface height at
  (x, y) (no lower than 5 mm above the table, stopping early on contact), close, lift 0.15 m. Success: a block
  is held after lifting (both fingers touch it and are not closed on nothing).
- ``place(x, y, theta)``: the held block is carried top-down to (x, y) with the gripper at yaw theta, lowered
  until its bottom is 1 cm above the surface height there (or it touches), and released. Success: it came to
  rest inside the workspace; the outcome says where it stands.

A spatula (Ravens's sweeping tool, ``gripper = "spatula"``) pushes with its blade's edge about 3.5 mm above the
table, so that it sweeps what lies there, and neither picks nor places. A block joined to others (a rope's bead, see
:meth:`~romannet.sim.scene.Scene.join`) drags them along: a pick lifts it only 0.02 m (Ravens's rope lift), it is
carried to the place at 0.1 m/s instead of jumping there, and the gripper holding it stays in view between the
pick and the place.

Poses are metres and radians in the world frame (see :mod:`romannet.sim.scene`); theta turns the gripper's x axis
(the jaws' closing direction, the push direction) to (cos theta, sin theta); a pixel action's pose comes from
:class:`~romannet.sim.actions.ActionGrid`.

The height map fuses every camera view of the configuration (see :func:`~romannet.sim.heightmap.fuse_views`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet

from romannet.errors import RomannetError
from romannet.sim import PRIMITIVES
from romannet.sim.actions import WorldAction
from romannet.sim.arrangements import ArrangementCase
from romannet.sim.camera import Camera, CameraImage
from romannet.sim.config import WorkbenchConfig, WorkspaceConfig
from romannet.sim.grippers import FloatingGripper, ParallelJawGripper, Spatula, SuctionCup
from romannet.sim.heightmap import (
    MapGrid,
    change_threshold_cells,
    changed_cells,
    clearance_height,
    fuse_views,
    surface_height,
)
from romannet.sim.scene import Scene, SceneObject, StackHeight
from romannet.sim.shapes import SHAPE_NAMES, SHAPES

PUSH_LENGTH = 0.10  # m
PUSH_HEIGHT = 0.01  # fingertips above the table while pushing (m)
PICK_DEPTH = 0.03  # fingertips below the surface height before closing (m)
PICK_FLOOR = 0.005  # lowest fingertip height above the table for a pick (m)
LIFT = 0.15  # m
DRAG_LIFT = 0.02  # m a pick lifts a block joined to others: the rest of the rope stays on the table
DRAG_SPEED = 0.1  # m/s a block joined to others is carried at: the rope follows without whipping
PLACE_CLEARANCE = 0.01  # the held block's bottom above the surface when released (m)
APPROACH_MARGIN = 0.02  # m above everything under the gripper where a primitive starts
FOOTPRINT_RADIUS = 0.07  # m, covers the palm (0.105 m long) at any yaw


def grasp_height(surface: float) -> float:
    """The fingertips' height (m) a pick closes at over a surface ``surface`` m high: PICK_DEPTH below it, no lower
    than PICK_FLOOR."""
    return max(surface - PICK_DEPTH, PICK_FLOOR)


@dataclass(frozen=True)
class Observation:
    """What the robot sees: colour map (H, W, 3) uint8, height map (H, W) float32 metres, and the frame of the
    first camera view (the only one in the paper's set-up)."""

    color: np.ndarray
    height: np.ndarray
    camera: CameraImage


@dataclass(frozen=True)
class Snapshot:
    """A saved physics state of the workbench (see :meth:`Workbench.snapshot`)."""

    state: int
    held: SceneObject | None
    observation: Observation | None


@dataclass(frozen=True)
class Outcome:
    """Result of one motion primitive."""

    primitive: str
    success: bool
    #: A short human-readable reason ("perturbed the scene", "fingers closed on nothing", ...).
    detail: str
    #: Height-map cells that changed (every primitive measures it; push success is decided by it).
    changed_cells: int
    #: The block picked (now held) or placed (now released), if any.
    object: SceneObject | None = None
    #: Where the placed block's origin came to rest (m).
    object_position: tuple[float, float, float] | None = None


def clutter_capacity(workspace: WorkspaceConfig) -> int:
    """The most blocks random clutter drops on ``workspace``: as many as cover it in one layer, each lying on its
    largest face (the workspace's area over the mean largest face of the 8 shapes, 0.0037 m^2: 54 on the paper's
    0.448 m square). Beyond that they pile up and fall off the table, and the drop slows steeply (each block settles
    on the ones below it)."""
    (width, depth) = (2 * half for half in workspace.half_extents)
    largest_faces = [math.prod(sorted(shape.size)[1:]) for shape in SHAPES.values()]
    return math.floor(width * depth / (sum(largest_faces) / len(largest_faces)))


def check_clutter(objects: int, workspace: WorkspaceConfig, what: str) -> None:
    """Refuse, in one line, more clutter than ``workspace`` holds (``what`` names the setting)."""
    capacity = clutter_capacity(workspace)
    if objects > capacity:
        raise RomannetError(f"{what} = {objects}: the workspace holds at most {capacity} dropped blocks (one layer "
                            "of them; more pile up, fall off and take minutes to drop)")


class Workbench:
    """One simulated workbench in its own PyBullet client (DIRECT mode)."""

    def __init__(self, config: WorkbenchConfig | None = None, seed: int = 0) -> None:
        self.config = config or WorkbenchConfig()
        self.grid = MapGrid(self.config.heightmap.resolution, self.config.workspace)
        self.cameras = tuple(Camera(view) for view in self.config.camera.single_views())
        self.camera = self.cameras[0]
        self.scene = Scene(self.config.physics, self.config.workspace)
        self.change_threshold = change_threshold_cells(self.grid.resolution)
        self.gripper: FloatingGripper
        self.reset(seed)

    # -- life cycle -------------------------------------------------------------------------------------------

    def reset(self, seed: int) -> None:
        """Empty the scene; ``seed`` fixes every random draw (drops, depth noise) from here on."""
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self._noise_rng = np.random.default_rng([seed, 1])
        self.clear()

    def clear(self) -> None:
        """Empty the scene and make the gripper again, the seed's random draws going on from where they are (a
        task lays out its scene again this way when a layout leaves no room)."""
        self.scene.reset()
        if self.config.gripper == "suction":
            self.gripper = SuctionCup(self.scene, self.config.suction_tip_radius)
        else:
            self.gripper = {"parallel-jaw": ParallelJawGripper, "spatula": Spatula}[self.config.gripper](self.scene)
        self._observation: Observation | None = None

    def close(self) -> None:
        """Release the physics client."""
        self.scene.close()

    def __enter__(self) -> Workbench:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def drop_random(self, count: int, shapes: tuple[str, ...] = SHAPE_NAMES,
                    region: tuple[tuple[float, float], tuple[float, float]] | None = None) -> list[SceneObject]:
        """Drop ``count`` random blocks of ``shapes`` over ``region`` (see :meth:`Scene.drop_random`); more than the
        workspace holds (``clutter_capacity``) is refused."""
        check_clutter(count, self.config.workspace, "the number of blocks to drop")
        dropped = self.scene.drop_random(count, self.rng, shapes, region)
        self._observation = None
        return dropped

    def scatter(self, count: int, shape_name: str) -> list[SceneObject]:
        """Place ``count`` blocks of ``shape_name`` apart at random (see :meth:`Scene.scatter`)."""
        placed = self.scene.scatter(count, self.rng, shape_name)
        self._observation = None
        return placed

    def move(self, obj: SceneObject, x: float, y: float, yaw: float) -> None:
        """Put a block down on the table at (``x``, ``y``) (m), turned ``yaw`` (rad), and let the scene settle (a
        task's supply of objects: Ravens's palletizing-boxes)."""
        self.scene.move(obj, (x, y, 0.0), (0.0, 0.0, yaw))
        self.scene.settle()
        self._observation = None

    def load_case(self, case: ArrangementCase) -> list[SceneObject]:
        """Place the objects of an arrangement case exactly, then let the scene settle."""
        spawned = [
            self.scene.spawn(obj.shape, obj.position, tuple(np.radians(obj.rpy_deg)), obj.color)
            for obj in case.objects
        ]
        self.scene.settle()
        self._observation = None
        return spawned

    # -- seeing -----------------------------------------------------------------------------------------------

    def observe(self) -> Observation:
        """Render every camera view and build the fused colour and height maps (cached until the scene changes)."""
        if self._observation is None:
            images = [camera.render(self.scene.client, self._noise_rng) for camera in self.cameras]
            views = [(camera.points(image), image.color.reshape(-1, 3)) for camera, image in zip(
                self.cameras, images, strict=True)]
            color, height = fuse_views(views, self.grid, self.config.heightmap.max_height)
            self._observation = Observation(color=color, height=height, camera=images[0])
        return self._observation

    def surface_height(self, x: float, y: float) -> float:
        """Height-map value (m) at workspace point (x, y)."""
        return surface_height(self.observe().height, self.grid, x, y)

    def clearance_height(self, x: float, y: float, radius: float = FOOTPRINT_RADIUS) -> float:
        """Highest surface (m) within ``radius`` of (x, y): the gripper can start above it."""
        return clearance_height(self.observe().height, self.grid, x, y, radius)

    # -- primitives -----------------------------------------------------------------------------------------

    def push(self, x: float, y: float, theta: float) -> Outcome:
        """Push 0.10 m along theta from (x, y) with the gripper closed."""
        self._check_pose("push", x, y, theta)
        if self.gripper.held is not None:
            raise RomannetError("push: the gripper holds a block; place it first")
        before = self.observe().height
        gripper = self.gripper
        gripper.close_empty()
        gripper.teleport((x, y, self.clearance_height(x, y) + APPROACH_MARGIN), theta)
        push_height = PUSH_HEIGHT if gripper.push_height is None else gripper.push_height
        gripper.move((x, y, push_height), self.config.physics.approach_speed, stop_on_contact=True)
        start = gripper.tool_position()
        end = start + PUSH_LENGTH * np.array([math.cos(theta), math.sin(theta), 0.0])
        gripper.move(end, self.config.physics.push_speed)
        changed = self._finish(before)
        success = changed > self.change_threshold
        detail = "perturbed the scene" if success else "no change detected"
        return Outcome("push", success, detail, changed)

    def pick(self, x: float, y: float, theta: float) -> Outcome:
        """Top-down grasp at (x, y) with the jaws closing along theta, then lift."""
        self._check_pose("pick", x, y, theta)
        if self.gripper.held is not None:
            raise RomannetError("pick: the gripper already holds a block")
        before = self.observe().height
        grasp_z = grasp_height(self.surface_height(x, y))
        gripper = self.gripper
        gripper.prepare_pick()
        start_z = self.clearance_height(x, y) + APPROACH_MARGIN
        gripper.teleport((x, y, start_z), theta)
        gripper.move((x, y, grasp_z), self.config.physics.approach_speed, stop_on_contact=True)
        gripper.grip()
        dragging = gripper.held is not None and self.scene.is_joined(gripper.held)
        lifted = gripper.tool_position() + np.array([0.0, 0.0, DRAG_LIFT if dragging else LIFT])
        gripper.move(lifted, DRAG_SPEED if dragging else self.config.physics.move_speed)
        held = gripper.holding()
        if held is not None:
            gripper.lock(held)
        changed = self._finish(before)
        if held is None:
            return Outcome("pick", False, "nothing held after lifting", changed)
        return Outcome("pick", True, f"holding a {held.shape.name}", changed, object=held)

    def place(self, x: float, y: float, theta: float) -> Outcome:
        """Carry the held block top-down to (x, y) at yaw theta and release it at the surface height there."""
        self._check_pose("place", x, y, theta)
        if self.gripper.held is None:
            raise RomannetError("place: the gripper holds nothing")
        before = self.observe().height
        gripper = self.gripper
        drop = gripper.held_drop()
        if self.scene.is_joined(gripper.held):
            # A jump would tear the rope apart: carry it there, low. The map shows this gripper, still over the
            # pick, so the block is let down towards the table, stopping on whatever it meets.
            release_z = drop + PLACE_CLEARANCE
            gripper.move((x, y, max(release_z, float(gripper.tool_position()[2]))), DRAG_SPEED, theta=theta)
        else:
            release_z = self.surface_height(x, y) + drop + PLACE_CLEARANCE
            start_z = max(self.clearance_height(x, y) + drop + APPROACH_MARGIN, release_z)
            gripper.teleport((x, y, start_z), theta)
        gripper.move((x, y, release_z), self.config.physics.approach_speed, stop_on_contact=True)
        released = gripper.unlock()
        gripper.open()
        gripper.move(gripper.tool_position() + np.array([0.0, 0.0, 0.05]), self.config.physics.move_speed)
        changed = self._finish(before)
        assert released is not None
        position, _ = self.scene.pose(released)
        where = tuple(float(v) for v in position)
        if not self.scene.in_workspace(released):
            return Outcome("place", False, "the block left the workspace", changed, released, where)
        return Outcome("place", True, f"released the {released.shape.name}", changed, released, where)

    def act(self, action: WorldAction) -> Outcome:
        """Execute a world action (see :class:`~romannet.sim.actions.ActionGrid` for a pixel action's)."""
        if action.primitive not in PRIMITIVES:
            raise RomannetError(f"unknown primitive {action.primitive!r} (expected one of {', '.join(PRIMITIVES)})")
        return getattr(self, action.primitive)(action.x, action.y, action.theta)

    # -- looking ahead ------------------------------------------------------------------------------------

    def snapshot(self) -> Snapshot:
        """Save the physics state, so that an action can be tried and undone (the oracles look ahead)."""
        self.gripper.park()
        state = pybullet.saveState(physicsClientId=self.scene.client)
        return Snapshot(state, self.gripper.held, self._observation)

    def restore(self, snapshot: Snapshot, discard: bool = True) -> None:
        """Return to ``snapshot`` (blocks must not have been removed since); ``discard`` frees it."""
        if self.gripper.held is not None:
            self.gripper.unlock()
        pybullet.restoreState(snapshot.state, physicsClientId=self.scene.client)
        if snapshot.held is not None:
            self.gripper.lock(snapshot.held)
        self.gripper.park()
        self._observation = snapshot.observation
        if discard:
            pybullet.removeState(snapshot.state, physicsClientId=self.scene.client)

    # -- scene queries ------------------------------------------------------------------------------------

    def held_object(self) -> SceneObject | None:
        """The block in the gripper, if any."""
        return self.gripper.held

    def stack_height(self) -> StackHeight:
        """The tallest stack in the workspace (the held block does not count)."""
        return self.scene.stack_height(exclude=self._held_ids())

    def stack_top(self) -> SceneObject | None:
        """The block on top of the tallest stack (the highest such block, then the one nearest the centre)."""
        return self.scene.tallest_stack(exclude=self._held_ids())[1]

    def objects_in_workspace(self) -> list[SceneObject]:
        """Blocks over the workspace (the held block does not count)."""
        return self.scene.objects_in_workspace(exclude=self._held_ids())

    @property
    def removed(self) -> list[SceneObject]:
        """Blocks taken out of the scene, in order."""
        return self.scene.removed

    def remove(self, obj: SceneObject) -> None:
        """Take a block out of the scene (a picked block in the clutter tasks); a held block is let go first."""
        if self.gripper.held is obj:
            self.gripper.unlock()
            self.gripper.open()
        self.scene.remove(obj)
        self._observation = None

    def describe(self) -> dict[str, Any]:
        """The scene for scene.json: workspace bounds, map resolution and size, camera, every block's pose."""
        held = self.gripper.held
        workspace = self.config.workspace
        return {
            "workspace": {"x": list(workspace.x), "y": list(workspace.y),
                          "frame": "world frame, table top z = 0, z up"},
            "heightmap": {
                "resolution": self.grid.resolution,
                "shape": list(self.grid.shape),
                "convention": f"cell [i, j] covers x = {workspace.x[0]} + (j + 0.5) res, "
                f"y = {workspace.y[0]} + (i + 0.5) res",
            },
            "camera": {"width": self.camera.config.width, "height": self.camera.config.height,
                       "fx": self.camera.config.fx, "fy": self.camera.config.fy,
                       "position": list(self.camera.config.position), "target": list(self.camera.config.target)},
            "seed": self.seed,
            "held": held.body if held is not None else None,
            "objects": self.scene.describe(),
        }

    # -- internals ----------------------------------------------------------------------------------------

    def _held_ids(self) -> tuple[int, ...]:
        return (self.gripper.held.body,) if self.gripper.held is not None else ()

    def _finish(self, before: np.ndarray) -> int:
        """Park the gripper, let the scene settle, look again; returns the changed height-map cells."""
        self.gripper.park()
        self.scene.settle(ignore=self._held_ids())
        self._observation = None
        return changed_cells(before, self.observe().height)

    def _check_pose(self, primitive: str, x: float, y: float, theta: float) -> None:
        check_pose(primitive, x, y, theta, self.config.workspace)


def check_pose(primitive: str, x: float, y: float, theta: float, workspace: WorkspaceConfig) -> None:
    """Refuse, in one line, a primitive's pose that is not finite or lies outside ``workspace``."""
    if not all(math.isfinite(v) for v in (x, y, theta)):
        raise RomannetError(f"{primitive}: the pose ({x}, {y}, {theta}) is not finite")
    if not workspace.contains(x, y):
        raise RomannetError(
            f"{primitive}: ({x:.3f}, {y:.3f}) m is outside the workspace "
            f"(x {workspace.x[0]}..{workspace.x[1]}, y {workspace.y[0]}..{workspace.y[1]} m)"
        )
