"""``robot.toml``: the robot's address, tool, safety envelope, workspace, camera and calibration, as typed sections
loaded with the same helpers as the run's configuration (an unknown key or a wrong value is refused in one line
naming it).

Frame: the robot's base frame, metres (x, y, z as the controller reports the tool's position), z up. The workspace
(the height map's rectangle) is given in it, and the table's height ``table_z``: heights in the maps are metres above
the table, so the workspace frame of the simulation is the base frame moved down by ``table_z``. The defaults are the
simulated robot's (``--arm sim --camera sim``): its base stands 0.6 m in front of the paper's workspace.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

from romannet.errors import RomannetError
from romannet.sim.config import WorkspaceConfig
from romannet.typed_config import above, at_least, build, load_toml, within


@dataclass(frozen=True)
class ArmConfig:
    """The arm and how it moves (m, m/s, m/s^2, base frame)."""

    #: "ur": a Universal Robots arm through ``ur_rtde``; "sim": the simulated arm.
    backend: Literal["ur", "sim"] = "sim"
    #: The controller's address (the UR backend).
    host: str = ""
    #: Free-space linear moves.
    speed: float = 0.25
    acceleration: float = 0.5
    #: Guarded descents (which stop on contact) and pushes.
    approach_speed: float = 0.1
    #: Where the tool waits between primitives, out of the camera's view (x, y, z of the tool point; yaw 0).
    home: tuple[float, float, float] = (0.0, 0.15, 0.4)
    #: The tool point's height above the table between a primitive's points.
    travel_height: float = 0.2
    #: The TCP set on the controller at start (x, y, z, rx, ry, rz: the tool point from the flange, m and a
    #: rotation vector); empty: the one set on the teach pendant.
    tcp: tuple[float, ...] = ()
    #: rad: the tool's yaw on the flange; the UR backend turns every target by it so that a pose's yaw is the tool's
    #: x axis (the jaws' closing direction) in the base frame.
    yaw_offset: float = 0.0

    def __post_init__(self) -> None:
        above(self, 0.0, "speed", "acceleration", "approach_speed", "travel_height")
        if len(self.tcp) not in (0, 6):
            raise ValueError(f"tcp must be empty or 6 values (x, y, z, rx, ry, rz), got {len(self.tcp)}")


@dataclass(frozen=True)
class ToolConfig:
    """The end effector: a suction cup on the tool's digital I/O, or a Robotiq-style parallel gripper."""

    kind: Literal["suction", "parallel-jaw"] = "suction"
    #: The tool digital output that opens the vacuum valve (0 or 1).
    suction_output: int = 0
    #: The tool digital input of the vacuum sensor, high while a part is held (0 or 1).
    vacuum_input: int = 0
    #: s waited after the valve switches before the sensor is read.
    settle_time: float = 0.3
    #: The Robotiq URCap's socket on the controller (the parallel gripper).
    gripper_port: int = 63352
    #: The gripper's speed and force, 0..255.
    gripper_speed: int = 255
    gripper_force: int = 100

    def __post_init__(self) -> None:
        within(self, 0, 1, "suction_output", "vacuum_input")
        within(self, 0, 255, "gripper_speed", "gripper_force")
        within(self, 1, 65535, "gripper_port")
        at_least(self, 0.0, "settle_time")


@dataclass(frozen=True)
class EnvelopeConfig:
    """The safety envelope, base frame: every target of the tool point must lie in the box x x y x [floor, top]
    and every move keep to the speed limits, or it is refused and nothing moves."""

    x: tuple[float, float] = (-0.4, 0.4)
    y: tuple[float, float] = (0.1, 0.95)
    #: The lowest the tool point may go (m): the table top and what the tool must keep clear of it.
    floor: float = 0.004
    #: The highest (m).
    top: float = 0.6
    max_speed: float = 1.0
    max_acceleration: float = 1.5

    def __post_init__(self) -> None:
        for name, (low, high) in (("x", self.x), ("y", self.y), ("floor..top", (self.floor, self.top))):
            if not low < high:
                raise ValueError(f"the envelope's {name} range [{low}, {high}] m is empty")
        above(self, 0.0, "max_speed", "max_acceleration")


@dataclass(frozen=True)
class CameraSettings:
    """The camera above the workspace."""

    #: "realsense", "recorded" (a session folder, ``session``) or "sim" (the simulated camera).
    backend: Literal["realsense", "recorded", "sim"] = "sim"
    #: The RealSense's serial number ("" = the only one connected).
    serial: str = ""
    width: int = 640
    height: int = 480
    fps: int = 30
    #: Depth frames averaged per observation (each pixel over its valid readings); 1: the latest frame.
    frames: int = 5
    #: The calibration file (``romannet robot calibrate`` writes it), relative to robot.toml's folder; "": none
    #: (the simulated camera then has its true pose; a real camera makes no maps without one).
    calibration: str = ""
    #: The recorded session folder the "recorded" backend plays, relative to robot.toml's folder.
    session: str = ""

    def __post_init__(self) -> None:
        at_least(self, 1, "width", "height", "fps", "frames")


@dataclass(frozen=True)
class CalibrationConfig:
    """``romannet robot calibrate``: an ArUco marker fixed on the tool, facing the camera, moved over a grid."""

    #: OpenCV's predefined dictionary of the marker, and its id.
    dictionary: str = "DICT_4X4_50"
    marker_id: int = 0
    #: m: the marker's side (black border included).
    marker_size: float = 0.06
    #: The marker's centre in the tool frame (m; x along the jaws' closing direction, z along the tool axis, out of
    #: the flange: a negative z is above the tool point).
    marker_offset: tuple[float, float, float] = (0.0, 0.0, -0.08)
    #: Positions along x, y and z: a grid over the workspace shrunk by ``margin`` a side, between ``heights``.
    grid: tuple[int, int, int] = (3, 3, 2)
    margin: float = 0.06
    #: m above the table: the tool point's lowest and highest layers.
    heights: tuple[float, float] = (0.12, 0.3)
    #: A calibration whose residual (RMS over the detections) exceeds this is refused.
    max_residual_mm: float = 3.0
    #: Fewer detections than this are refused.
    min_detections: int = 8

    def __post_init__(self) -> None:
        at_least(self, 0, "marker_id")
        above(self, 0.0, "marker_size", "max_residual_mm")
        at_least(self, 0.0, "margin")
        at_least(self, 4, "min_detections")
        if min(self.grid) < 1 or self.grid[0] * self.grid[1] * self.grid[2] < 4:
            raise ValueError(f"grid {list(self.grid)} must have at least 1 position per axis and 4 in all")
        if not 0 < self.heights[0] <= self.heights[1]:
            raise ValueError(f"heights {list(self.heights)} must be above the table, lowest first")


@dataclass(frozen=True)
class SimRobotConfig:
    """The simulated robot (``--arm sim``, ``--camera sim``)."""

    #: The base frame's origin in the simulated world (m; the axes are the world's). Its z is minus ``table_z``.
    base: tuple[float, float, float] = (0.0, -0.6, 0.0)
    #: Rehearse a protective stop: the simulated arm stops at its N-th linear move (0: never).
    protective_stop_after: int = 0

    def __post_init__(self) -> None:
        at_least(self, 0, "protective_stop_after")


@dataclass(frozen=True)
class RobotConfig:
    """Everything ``romannet robot`` needs to know of the robot."""

    #: The table top's height in the base frame (m): the maps' heights are above it.
    table_z: float = 0.0
    #: The height map's rectangle, x and y in the base frame.
    workspace: WorkspaceConfig = field(default_factory=lambda: WorkspaceConfig(x=(-0.224, 0.224), y=(0.376, 0.824)))
    arm: ArmConfig = field(default_factory=ArmConfig)
    tool: ToolConfig = field(default_factory=ToolConfig)
    envelope: EnvelopeConfig = field(default_factory=EnvelopeConfig)
    camera: CameraSettings = field(default_factory=CameraSettings)
    calibration: CalibrationConfig = field(default_factory=CalibrationConfig)
    sim: SimRobotConfig = field(default_factory=SimRobotConfig)

    def __post_init__(self) -> None:
        envelope, workspace = self.envelope, self.workspace
        if not (envelope.x[0] <= workspace.x[0] and workspace.x[1] <= envelope.x[1]
                and envelope.y[0] <= workspace.y[0] and workspace.y[1] <= envelope.y[1]):
            raise ValueError(f"the workspace (x {list(workspace.x)}, y {list(workspace.y)} m) must lie inside the "
                             f"envelope (x {list(envelope.x)}, y {list(envelope.y)} m)")
        x, y, z = self.arm.home
        if not (envelope.x[0] <= x <= envelope.x[1] and envelope.y[0] <= y <= envelope.y[1]
                and envelope.floor <= z <= envelope.top):
            raise ValueError(f"arm.home {list(self.arm.home)} m must lie inside the envelope (x {list(envelope.x)}, "
                             f"y {list(envelope.y)}, z [{envelope.floor}, {envelope.top}] m)")
        travel = self.table_z + self.arm.travel_height
        if not envelope.floor < travel <= envelope.top:
            raise ValueError(f"the travel height (table_z + arm.travel_height = {travel:g} m) must lie between the "
                             f"envelope's floor {envelope.floor} m and top {envelope.top} m")
        if max(self.arm.speed, self.arm.approach_speed) > envelope.max_speed:
            raise ValueError(f"arm.speed and arm.approach_speed must be at most envelope.max_speed "
                             f"({envelope.max_speed} m/s)")
        if self.arm.acceleration > envelope.max_acceleration:
            raise ValueError(f"arm.acceleration must be at most envelope.max_acceleration "
                             f"({envelope.max_acceleration} m/s^2)")


def load_robot_config(path: Path | None) -> RobotConfig:
    """``robot.toml`` at ``path`` (None: the simulated robot's defaults), its relative file names resolved against
    its folder; a missing file, an unknown key or a wrong value is refused in one line naming the file."""
    if path is None:
        return RobotConfig()
    data = load_toml(path)
    try:
        config = build(RobotConfig, data)
    except RomannetError as exc:
        raise RomannetError(f"{path}: {exc}") from None
    folder = path.parent
    camera = config.camera
    return replace(config, camera=replace(
        camera, calibration=str(folder / camera.calibration) if camera.calibration else "",
        session=str(folder / camera.session) if camera.session else ""))
