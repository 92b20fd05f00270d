"""Configuration of the simulated workbench: workspace, cameras, height map, physics and gripper.

Defaults are the paper's settings (a 0.448 m square workspace centred at the origin, one 640 x 480 camera with
fx = fy = 618.62, a 0.002 m / px height map); ``RAVENS_WORKBENCH`` holds the Ravens settings. A task names its
default workbench and the presets in ``romannet/presets/*.toml`` override it (the CPU presets use smaller camera
images and coarser maps).

Frame: the world frame of PyBullet, z up, the table top at z = 0, metres; the paper's workspace is centred at its
origin, the Ravens workspace lies in front of it (x 0.25..0.75 m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

from romannet.errors import RomannetError
from romannet.typed_config import above, at_least


@dataclass(frozen=True)
class WorkspaceConfig:
    """The rectangle of the table the robot works in and the height map covers: x and y ranges in metres, and the
    colour the simulated cameras see it in."""

    x: tuple[float, float] = (-0.224, 0.224)
    y: tuple[float, float] = (-0.224, 0.224)
    #: RGB in [0, 1]: a mid grey (the Ravens workbench's is Ravens's dark grey, ``RAVENS_WORKSPACE_COLOR``).
    color: tuple[float, float, float] = (0.55, 0.55, 0.57)

    def __post_init__(self) -> None:
        for name, (low, high) in (("x", self.x), ("y", self.y)):
            if not (math.isfinite(low) and math.isfinite(high) and low < high):
                raise RomannetError(f"workspace {name} range [{low}, {high}] m is not an increasing finite range")
        if len(self.color) != 3 or not all(0.0 <= channel <= 1.0 for channel in self.color):
            raise RomannetError(f"sim.workspace.color = {list(self.color)}: three channels (RGB), each in [0, 1]")

    @property
    def center(self) -> tuple[float, float]:
        """(x, y) of the centre (m)."""
        return ((self.x[0] + self.x[1]) / 2, (self.y[0] + self.y[1]) / 2)

    @property
    def half_extents(self) -> tuple[float, float]:
        """Half the width along x and half the depth along y (m)."""
        return ((self.x[1] - self.x[0]) / 2, (self.y[1] - self.y[0]) / 2)

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        """Whether (x, y) lies inside the rectangle shrunk by ``margin`` metres a side (edges included)."""
        return self.x[0] + margin <= x <= self.x[1] - margin and self.y[0] + margin <= y <= self.y[1] - margin

    def inner(self, margin: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """(low (x, y), high (x, y)) of the rectangle shrunk by ``margin`` metres a side, symmetric about the
        centre (the ranges random positions are drawn from)."""
        (cx, cy), (hx, hy) = self.center, self.half_extents
        return (cx - (hx - margin), cy - (hy - margin)), (cx + (hx - margin), cy + (hy - margin))


@dataclass(frozen=True)
class CameraView:
    """Where a camera stands and looks: metres, world frame."""

    position: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)


@dataclass(frozen=True)
class CameraConfig:
    """A pinhole RGB-D camera above the workspace, and any further views of the same model. Pixels, metres."""

    width: int = 640
    height: int = 480
    fx: float = 618.62
    fy: float = 618.62
    #: Camera centre (m). Straight above the workspace centre, high enough that a 5-block stack at the edge of
    #: the workspace stays in view; looking straight down keeps occlusion holes in the height map small.
    position: tuple[float, float, float] = (0.0, 0.0, 1.0)
    target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: Direction that is "up" in the camera image (+y: the image shows the table as seen from above, x right).
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)
    near: float = 0.1
    far: float = 2.0
    #: Standard deviation (m) of Gaussian noise added to the depth image; 0 = off (robustness studies only).
    depth_noise_std: float = 0.0
    #: More cameras of this model (image size, intrinsics, clip planes, noise) at other poses, fused with the one
    #: above into the height map: height = the highest point over all views, colour = the mean over the views
    #: that see the cell (Ravens fuses three views this way).
    extra_views: tuple[CameraView, ...] = ()

    def __post_init__(self) -> None:
        at_least(self, 1, "width", "height")
        above(self, 0.0, "fx", "fy", "near")
        above(self, self.near, "far")
        at_least(self, 0.0, "depth_noise_std")

    def single_views(self) -> tuple[CameraConfig, ...]:
        """One camera of this model per view, without further views: this camera's own first."""
        own = replace(self, extra_views=())
        return (own, *(replace(own, position=v.position, target=v.target, up=v.up) for v in self.extra_views))


@dataclass(frozen=True)
class HeightmapConfig:
    """The orthographic colour and height maps of the workspace."""

    #: Metres per cell; it must divide both sides of the workspace (the paper's 0.448 m: 0.002 -> 224 x 224).
    resolution: float = 0.002
    #: Heights are clipped to [0, max_height] metres above the table.
    max_height: float = 0.4

    def __post_init__(self) -> None:
        above(self, 0.0, "resolution", "max_height")


@dataclass(frozen=True)
class PhysicsConfig:
    """PyBullet stepping and the bounds that keep every motion finite."""

    timestep: float = 1.0 / 240.0
    solver_iterations: int = 50
    #: The scene counts as still when every object moves slower than these (m/s, rad/s).
    still_linear_speed: float = 0.005
    still_angular_speed: float = 0.05
    #: Whether a still scene also needs every object's spin below ``still_angular_speed``. The Ravens workbench
    #: turns it off, as Ravens's own settling waits on linear speeds only: manipulating-rope's 1 cm beads, held
    #: together by constraints, keep spinning in place while barely moving, so with it on nearly every settle of
    #: that task ran to ``max_settle_steps``.
    check_spin: bool = True
    #: Most steps spent settling after a drop or a primitive (then the scene is used as it is).
    max_settle_steps: int = 480
    #: Gripper speeds (m/s): in free space, going down until contact (slow enough that a touch is caught
    #: within 1 mm at 240 Hz), and pushing.
    move_speed: float = 1.0
    approach_speed: float = 0.25
    push_speed: float = 0.25
    #: Open PyBullet's own viewer (a GUI connection; ``--gui``) instead of running headless (DIRECT). It changes
    #: nothing of what is simulated or seen: the cameras render with the same software renderer either way.
    gui: bool = False

    def __post_init__(self) -> None:
        above(self, 0.0, "timestep", "still_linear_speed", "still_angular_speed", "move_speed", "approach_speed",
              "push_speed")
        at_least(self, 1, "solver_iterations", "max_settle_steps")


#: m: the suction cup's radius (its tip's, unless ``WorkbenchConfig.suction_tip_radius`` puts a thinner one under it).
SUCTION_CUP_RADIUS = 0.012
#: m: Ravens's suction tip (``suction-head.urdf``: the tip's collision is a cylinder of this radius, 28 mm long).
RAVENS_SUCTION_TIP_RADIUS = 0.001
#: Ravens's workspace (``ur5/workspace.urdf``): dark grey.
RAVENS_WORKSPACE_COLOR = (0.2, 0.2, 0.2)


@dataclass(frozen=True)
class WorkbenchConfig:
    """Everything the simulated workbench needs."""

    workspace: WorkspaceConfig = field(default_factory=WorkspaceConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    heightmap: HeightmapConfig = field(default_factory=HeightmapConfig)
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    #: The end effector: the paper's parallel-jaw gripper, Ravens's suction cup, or Ravens's spatula (a flat
    #: blade that only pushes: sweeping-piles).
    gripper: Literal["parallel-jaw", "suction", "spatula"] = "parallel-jaw"
    #: m: the radius of the suction gripper's tip, the part that comes down on an object. The default is the cup
    #: itself (a 12 mm radius: the paper's real-world bin picking); Ravens's suction ends in a thin tip 28 mm long
    #: under the cup (``RAVENS_SUCTION_TIP_RADIUS``, the Ravens workbench's), which picks an object right beside
    #: something taller where the cup comes down on that (towers-of-hanoi's disks around their rods).
    suction_tip_radius: float = SUCTION_CUP_RADIUS

    def __post_init__(self) -> None:
        if not 0.0 < self.suction_tip_radius <= SUCTION_CUP_RADIUS:
            raise RomannetError(f"sim.suction_tip_radius = {self.suction_tip_radius}: a tip under the cup has a "
                                f"radius above 0 and at most the cup's {SUCTION_CUP_RADIUS} m")


#: The Ravens workbench (Zeng et al. 2020): workspace x 0.25..0.75 m, y -0.5..0.5 m; three 640 x 480 RGB-D
#: cameras with fx = fy = 450 (front, left and right, each 0.75 m above the table, looking down at the
#: workspace at Ravens's angles); a 0.003125 m / px height map (320 rows along y x 160 columns along x); suction
#: through Ravens's thin tip; Ravens's dark grey workspace.
RAVENS_WORKBENCH = WorkbenchConfig(
    workspace=WorkspaceConfig(x=(0.25, 0.75), y=(-0.5, 0.5), color=RAVENS_WORKSPACE_COLOR),
    camera=CameraConfig(
        width=640, height=480, fx=450.0, fy=450.0,
        position=(1.0, 0.0, 0.75), target=(0.25, 0.0, 0.0), up=(0.0, 0.0, 1.0),
        extra_views=(
            CameraView(position=(0.0, 0.5, 0.75), target=(0.445, 0.055, 0.0)),
            CameraView(position=(0.0, -0.5, 0.75), target=(0.445, -0.055, 0.0)),
        ),
    ),
    heightmap=HeightmapConfig(resolution=0.003125),
    physics=PhysicsConfig(check_spin=False),
    gripper="suction",
    suction_tip_radius=RAVENS_SUCTION_TIP_RADIUS,
)
