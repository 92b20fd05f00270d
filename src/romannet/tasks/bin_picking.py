"""Mixed-item bin picking, the paper's real-world task (section V): two bins side by side fill the workspace, one
in each half along x; the robot picks the items out of the source bin with its suction cup and places them into
the other until the source bin is empty, and then the bins swap roles for the next trial. Pick and place.

The task judges from what the bench observes and the primitives' outcomes alone, so that it runs on a real robot
as it does in the simulation (``on_robot``; ``romannet robot train`` rehearses it on the simulated arm and camera).
The paper detects a pick by the suction feedback and an empty bin with a classifier; here:

- X: a pick holds an item (the vacuum sensor, on a robot); a place lets it go inside the destination bin (where it
  came to rest, in the simulation; where the tool released it, on a robot).
- P: the fraction of the source bin's occupied cells (inside its walls, higher than 1 cm in the height map) cleared
  since the trial began.
- Done: the source bin is empty (less than 4 cm^2 of its inside occupied) and nothing is held.
- At a trial's start the source bin is the fuller of the two, so a run resumed after a stop goes on where it was.

On the simulated workbench, which its reset empties, a trial lays out its scene: the two bins (walls 1 cm thick and
4 cm high along the edges of each half) and ``objects`` blocks of the 8 shapes dropped into one of them, drawn from
the seed. On a robot the bins and the items are where the world left them, and ``objects`` says how many items
there are (for the step cap and action efficiency).
"""

from __future__ import annotations

import numpy as np

from romannet.errors import RomannetError
from romannet.sim.bench import Bench
from romannet.sim.config import WorkbenchConfig, WorkspaceConfig
from romannet.sim.heightmap import MapGrid
from romannet.sim.scene import SceneObject
from romannet.sim.shapes import Part, Shape
from romannet.sim.workbench import Outcome, Workbench, clutter_capacity
from romannet.tasks.base import Judgement, Snap, Task, WorldAction, try_action

#: (low (x, y), high (x, y)) metres: a rectangle of the workspace.
Region = tuple[tuple[float, float], tuple[float, float]]

WALL = 0.01  # m thick
WALL_HEIGHT = 0.04  # m
_BIN_GAP = 0.005  # m between a bin's outside and the edge of its half of the workspace
#: m inside a half's edges where the bin's inside is judged: the wall, the gap and a centimetre, so that neither the
#: walls nor an item leaning on them counts as the bin's contents.
INSIDE_MARGIN = WALL + _BIN_GAP + 0.01
_DROP_MARGIN = 0.03  # m further in where the blocks are dropped, so that they fall inside the walls
OCCUPIED_HEIGHT = 0.01  # m: a cell higher than this holds an item
EMPTY_AREA = 0.0004  # m^2 (4 cm^2): a bin with less of its inside occupied is empty
_WALL_COLOR = (0.25, 0.35, 0.45)


def bin_halves(workspace: WorkspaceConfig) -> tuple[Region, Region]:
    """The workspace's two halves along x, (low x, y), (high x, y) each: bin 0 at low x, bin 1 at high x."""
    (x_low, x_high), (y_low, y_high) = workspace.x, workspace.y
    middle = (x_low + x_high) / 2
    return ((x_low, y_low), (middle, y_high)), ((middle, y_low), (x_high, y_high))


def shrunk(region: Region, margin: float) -> Region:
    """``region`` shrunk by ``margin`` metres a side."""
    (x_low, y_low), (x_high, y_high) = region
    return (x_low + margin, y_low + margin), (x_high - margin, y_high - margin)


def region_cells(grid: MapGrid, region: Region) -> np.ndarray:
    """(H, W) bool: the map cells whose centres lie in ``region``."""
    rows, cols = grid.shape
    xs, _ = grid.cell_center(0, np.arange(cols))
    _, ys = grid.cell_center(np.arange(rows), 0)
    (x_low, y_low), (x_high, y_high) = region
    return ((ys >= y_low) & (ys <= y_high))[:, None] & ((xs >= x_low) & (xs <= x_high))[None, :]


def tray_shape(name: str, size_x: float, size_y: float, wall: float, height: float) -> Shape:
    """A bin without a floor (the table is its floor) called ``name``: four walls ``wall`` thick and ``height``
    tall around a ``size_x`` x ``size_y`` outside (m)."""
    half_x, half_y, half_z = size_x / 2, size_y / 2, height / 2
    parts = (
        Part("box", offset=(-(half_x - wall / 2), 0.0, 0.0), half_extents=(wall / 2, half_y, half_z)),
        Part("box", offset=(half_x - wall / 2, 0.0, 0.0), half_extents=(wall / 2, half_y, half_z)),
        Part("box", offset=(0.0, -(half_y - wall / 2), 0.0), half_extents=(half_x - wall, wall / 2, half_z)),
        Part("box", offset=(0.0, half_y - wall / 2, 0.0), half_extents=(half_x - wall, wall / 2, half_z)),
    )
    return Shape(name, (size_x, size_y, height), parts)


def _contains(region: Region, x: float, y: float) -> bool:
    (x_low, y_low), (x_high, y_high) = region
    return x_low <= x <= x_high and y_low <= y <= y_high


class BinPicking(Task):
    """Empty the source bin into the other, with a suction cup."""

    name = "bin-picking"
    primitives = ("pick", "place")
    default_workbench = WorkbenchConfig(gripper="suction")
    on_robot = True

    def __init__(self, objects: int = 10) -> None:
        if objects < 1:
            raise ValueError(f"bin picking needs at least 1 object, got {objects}")
        self.objects = objects
        self.source = 0
        self._items = objects
        self._occupied_at_start = 0

    # -- the trial ----------------------------------------------------------------------------------------------

    def reset(self, bench: Bench, case: str | None = None) -> str:
        if isinstance(bench, Workbench):  # the simulation: its reset emptied the scene, which the trial lays out
            self._lay_out(bench, int(bench.rng.integers(2)))
        occupied = [self._occupied(bench, index) for index in (0, 1)]
        if max(occupied) == 0:
            raise RomannetError("bin picking: both bins look empty in the height map (nothing higher than "
                                f"{OCCUPIED_HEIGHT} m inside their walls): put the items into one of them")
        self.source = int(np.argmax(occupied))
        self._occupied_at_start = occupied[self.source]
        if isinstance(bench, Workbench):
            self._items = len(self._objects_in(bench, self.source))
        return f"bin-picking-{self.objects}"

    def _lay_out(self, bench: Workbench, source: int) -> None:
        """The two bins, and the blocks dropped into bin ``source``."""
        inside = self.insides(bench.config.workspace)[source]
        capacity = clutter_capacity(WorkspaceConfig(x=(inside[0][0], inside[1][0]), y=(inside[0][1], inside[1][1])))
        if self.objects > capacity:
            raise RomannetError(f"bin picking: {self.objects} objects do not fit in one layer in a bin of this "
                                f"workspace (at most {capacity})")
        for half in bin_halves(bench.config.workspace):
            (x_low, y_low), (x_high, y_high) = shrunk(half, _BIN_GAP)
            tray = tray_shape("bin", x_high - x_low, y_high - y_low, WALL, WALL_HEIGHT)
            bench.scene.add_fixture(tray, ((x_low + x_high) / 2, (y_low + y_high) / 2, 0.0), (0.0, 0.0, 0.0),
                                    _WALL_COLOR)
        bench.drop_random(self.objects, region=shrunk(inside, _DROP_MARGIN))

    @property
    def destination(self) -> int:
        """The bin the items go to."""
        return 1 - self.source

    @property
    def ideal_actions(self) -> int:
        return 2 * self._items

    def progress(self, bench: Bench) -> float:
        if not self._occupied_at_start:
            return 1.0
        return float(np.clip(1.0 - self._occupied(bench, self.source) / self._occupied_at_start, 0.0, 1.0))

    def judge(self, bench: Bench, outcome: Outcome) -> Judgement:
        success = outcome.success
        if outcome.primitive == "place":
            where = outcome.object_position
            inside = self.insides(bench.config.workspace)[self.destination]
            success = success and where is not None and _contains(inside, where[0], where[1])
        done = self.empty(bench, self.source) and bench.held_object() is None  # the last item placed too
        return Judgement(success, self.progress(bench), done=done)

    def empty(self, bench: Bench, index: int) -> bool:
        """Whether bin ``index`` looks empty in the height map (the paper's empty-bin check)."""
        return self._occupied(bench, index) < max(1, round(EMPTY_AREA / bench.grid.resolution**2))

    # -- the oracle (the simulation's) ---------------------------------------------------------------------------

    def oracle(self, bench: Workbench, snap: Snap) -> WorldAction:
        """Holding: place over the destination bin's centre. Empty-handed: pick the source bin's highest block at
        its centre, the first whose looked-ahead pick holds it; else the source bin's highest cell."""
        insides = self.insides(bench.config.workspace)
        if bench.held_object() is not None:
            (x_low, y_low), (x_high, y_high) = insides[self.destination]
            return snap(WorldAction("place", (x_low + x_high) / 2, (y_low + y_high) / 2, 0.0))
        objects = sorted(self._objects_in(bench, self.source), key=lambda obj: -float(bench.scene.bounds(obj)[1][2]))
        for obj in objects:
            position, _ = bench.scene.pose(obj)
            action = snap(WorldAction("pick", float(position[0]), float(position[1]), 0.0))
            if try_action(bench, action).success:
                return action
        height = np.where(region_cells(bench.grid, insides[self.source]), bench.observe().height, -np.inf)
        row, col = np.unravel_index(int(np.argmax(height)), height.shape)
        x, y = bench.grid.cell_center(row, col)
        return snap(WorldAction("pick", x, y, 0.0))

    # -- the bins -------------------------------------------------------------------------------------------------

    @staticmethod
    def insides(workspace: WorkspaceConfig) -> tuple[Region, Region]:
        """Where each bin's contents are judged: its half of the workspace inside the walls, with a margin."""
        low, high = bin_halves(workspace)
        return shrunk(low, INSIDE_MARGIN), shrunk(high, INSIDE_MARGIN)

    def _occupied(self, bench: Bench, index: int) -> int:
        """The occupied cells inside bin ``index``."""
        inside = region_cells(bench.grid, self.insides(bench.config.workspace)[index])
        return int(np.count_nonzero(inside & (bench.observe().height > OCCUPIED_HEIGHT)))

    def _objects_in(self, bench: Workbench, index: int) -> list[SceneObject]:
        """The simulated blocks whose origins lie inside bin ``index``."""
        inside = self.insides(bench.config.workspace)[index]
        positions = ((obj, bench.scene.pose(obj)[0]) for obj in bench.objects_in_workspace())
        return [obj for obj, position in positions if _contains(inside, float(position[0]), float(position[1]))]
