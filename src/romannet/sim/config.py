"""Configuration of the simulated workbench: camera, height map, physics and gripper.

Defaults are the paper's settings (640 x 480 camera, fx = fy = 618.62, 0.002 m / px height map); the presets in
``romannet/presets/*.toml`` override them (the CPU preset uses a smaller camera image and a coarser map).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

#: Side of the square workspace in metres; the workspace frame has its origin at the centre, on the table.
WORKSPACE_SIZE = 0.448


@dataclass(frozen=True)
class CameraConfig:
    """A pinhole RGB-D camera above the workspace. Pixels, metres, workspace frame."""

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


@dataclass(frozen=True)
class HeightmapConfig:
    """The orthographic colour and height maps of the workspace."""

    #: Metres per cell; the map has round(0.448 / resolution) cells a side (0.002 -> 224 x 224).
    resolution: float = 0.002
    #: Heights are clipped to [0, max_height] metres above the table.
    max_height: float = 0.4


@dataclass(frozen=True)
class PhysicsConfig:
    """PyBullet stepping and the bounds that keep every motion finite."""

    timestep: float = 1.0 / 240.0
    solver_iterations: int = 50
    #: The scene counts as still when every object moves slower than these (m/s, rad/s).
    still_linear_speed: float = 0.005
    still_angular_speed: float = 0.05
    #: Most steps spent settling after a drop or a primitive (then the scene is used as it is).
    max_settle_steps: int = 480
    #: Gripper speeds (m/s): in free space, going down until contact (slow enough that a touch is caught
    #: within 1 mm at 240 Hz), and pushing.
    move_speed: float = 1.0
    approach_speed: float = 0.25
    push_speed: float = 0.25


@dataclass(frozen=True)
class WorkbenchConfig:
    """Everything the simulated workbench needs."""

    camera: CameraConfig = field(default_factory=CameraConfig)
    heightmap: HeightmapConfig = field(default_factory=HeightmapConfig)
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    gripper: Literal["parallel-jaw", "suction"] = "parallel-jaw"
