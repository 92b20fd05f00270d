"""What the Ravens-10 tasks (Zeng et al. 2020, Transporter Networks) share: goals with partial credit, random
free poses for what a task spawns, the step limit in pick-and-place pairs, and the oracle.

Adding a task (one file in this package):

1. Subclass :class:`RavensTask`; set ``name`` (the task's name, e.g. ``"align-box-corner"``) and ``max_steps``
   (the pick-and-place pairs an episode may take, from the Ravens table).
2. Implement :meth:`RavensTask.build`: spawn the fixtures (:meth:`RavensTask.add_fixture`: static, never picked)
   and the objects (:meth:`RavensTask.add_object`) at random free poses, and return the goals in the order they
   are to be met: :class:`PoseGoal` (objects to target poses) or :class:`ZoneGoal` (objects into a zone), each
   with its share of the episode's reward (the shares sum to 1). Where a spawn finds no free pose, raise
   :class:`NoRoom`: the scene is emptied and drawn again (up to 10 layouts), the draws going on from the seed.
3. Add the class to ``RAVENS_TASKS`` in ``romannet/tasks/ravens/__init__.py``. That registers the task name
   (``make_task``, ``romannet evaluate --task``), the Gymnasium id (``romannet/AlignBoxCorner-v0``) and the
   oracle benchmark.

Reward (Ravens's): the goals are met one after the other; the episode's total is the reward of the goals met so
far plus the partial credit of the current one, in [0, 1]; a goal counts as met once its credit is within 0.01
of its reward, and stays met. Success: the total exceeds 0.99. Pose goals credit each matched object with
reward / objects: its xy within ``tolerance`` (0.01 m) of a target it may go to and its yaw within 15 degrees
modulo the objects' symmetry, one object per target. Zone goals credit the fraction of the objects' volume
(sample points) inside the zone.

Oracle (Ravens's): of the current goal's unmatched objects, pick the one farthest from its nearest free target,
at a cell drawn uniformly from its visible top (cells where the height map shows it; a task may narrow them in
:meth:`RavensTask.pick_cells`), the suction cup turned to the object's yaw modulo its symmetry (the cup grips at
any yaw; turned so, every pick holds its object the same way round, so that a learner sees one canonical
object in the pick's rotated view and one canonical target in the place's); while holding, place at that target:
the gripper turned and positioned so that the object lands at the target pose (target pose x pick offset), on the
action grid's nearest cell and rotation, turned to the yaw nearest its own of those its symmetry allows (an
object of any yaw, symmetry 0, lands unturned).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pybullet
from scipy.spatial import ConvexHull

from romannet.errors import RomannetError
from romannet.sim.config import RAVENS_WORKBENCH, WorkbenchConfig
from romannet.sim.scene import SceneObject
from romannet.sim.shapes import COLORS, Shape
from romannet.sim.workbench import Outcome, Workbench
from romannet.tasks.base import Judgement, Snap, Task, WorldAction

#: An episode succeeds when its total exceeds this (Ravens keeps such demonstrations only).
SUCCESS_THRESHOLD = 0.99
#: A goal is met once its credit is within this of its reward.
GOAL_MET_TOLERANCE = 0.01
_FREE_POSE_TRIES = 200  # random poses tried before a spawn is called impossible
_LAYOUT_TRIES = 10  # layouts drawn for an episode before its scene is called impossible
#: Ravens's pure green, of its drawn markers (``corner-template.urdf``, ``square-template.urdf``): brighter than the
#: palette's green.
RAVENS_GREEN = (0.0, 1.0, 0.0)
#: Ravens's palette (its ``utils.COLORS``, read in the repository): the simulator's ten colours, but for a brighter
#: red, 255 where the simulator's palette (Tableau's) has 225 in the red channel (Ravens's ell.urdf has it too).
RAVENS_COLORS: dict[str, tuple[float, float, float]] = {**COLORS, "red": (1.0, 87 / 255, 89 / 255)}
#: Ravens's stands' three browns, light, mid and dark, from the stand's -y end to its +y end (stacking/stand.urdf,
#: hanoi/stand.urdf): they show which end is which.
STAND_BROWNS = ((0.91764706, 0.68823529, 0.55882353), RAVENS_COLORS["brown"], (0.30588235, 0.22941176, 0.18627451))
#: Ravens's ``color_random_brown``: the palette's brown times a shade drawn in this range.
BROWN_SHADES = (0.5, 1.5)
_SPAWN_GAP = 0.01  # m between the footprints of spawned things
_VISIBLE_HEIGHT = 0.01  # m: a cell shows an object when the map is within this of the object's top
_VISIBLE_MARGIN = 0.004  # m: picks stay this far inside the object's outline
_SAMPLES_PER_AXIS = 4  # zone credit: sample points per box edge of each part


class NoRoom(RomannetError):
    """A layout left no room for one of the scene's things; the task draws the scene again."""


@dataclass(frozen=True)
class Target:
    """A planar pose: x, y in metres, yaw in radians."""

    x: float
    y: float
    yaw: float = 0.0

    def compose(self, x: float, y: float, yaw: float = 0.0) -> Target:
        """The pose (x, y, yaw) given in this pose's frame, in the world frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Target(self.x + c * x - s * y, self.y + s * x + c * y, self.yaw + yaw)


def random_brown(rng: np.random.Generator) -> tuple[float, float, float]:
    """A brown (RGB in [0, 1]) at a shade drawn from ``rng``, as Ravens colours its boxes (``color_random_brown``)."""
    shade = float(rng.uniform(*BROWN_SHADES))
    brown = RAVENS_COLORS["brown"]
    return (shade * brown[0], shade * brown[1], shade * brown[2])


def planar_pose(bench: Workbench, obj: SceneObject) -> Target:
    """Where ``obj`` is: its origin's x, y and its yaw."""
    position, orientation = bench.scene.pose(obj)
    return Target(float(position[0]), float(position[1]), float(pybullet.getEulerFromQuaternion(orientation)[2]))


def yaw_difference(a: float, b: float, symmetry: float) -> float:
    """|a - b| in radians modulo ``symmetry`` (the turn that leaves the object looking the same; 0: any turn)."""
    if symmetry <= 0:
        return 0.0
    d = (a - b) % symmetry
    return min(d, symmetry - d)


@dataclass
class Goal:
    """Objects to bring to targets, worth ``reward`` of the episode when met.

    ``allowed`` (objects x targets, bool) says which object may go to which target (None: any to any); each
    target takes one object. ``symmetry`` (rad) is the objects' yaw symmetry (a cube: pi / 2; 0: any yaw);
    ``symmetries``, one per object, replaces it where the objects differ (the shapes of a kit).
    """

    objects: list[SceneObject]
    targets: list[Target]
    reward: float
    allowed: np.ndarray | None = None
    symmetry: float = 2 * math.pi
    tolerance: float = 0.01
    yaw_tolerance: float = math.radians(15)
    symmetries: tuple[float, ...] | None = None
    _allowed: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        shape = (len(self.objects), len(self.targets))
        self._allowed = np.ones(shape, bool) if self.allowed is None else np.asarray(self.allowed, bool)
        if self._allowed.shape != shape or not self.objects or not 0 < self.reward <= 1:
            raise RomannetError(f"a goal needs objects, an allowed matrix of {shape} and a reward in (0, 1]")
        if self.symmetries is not None and len(self.symmetries) != len(self.objects):
            raise RomannetError(f"a goal of {len(self.objects)} objects needs as many symmetries")

    def credit(self, bench: Workbench) -> float:
        """The goal's partial credit now, in [0, reward]."""
        raise NotImplementedError

    def symmetry_of(self, obj: SceneObject) -> float:
        """The yaw symmetry (rad) of ``obj``, one of the goal's objects."""
        return self.symmetry if self.symmetries is None else self.symmetries[self.objects.index(obj)]

    def at_target(self, bench: Workbench, obj: SceneObject, target: Target) -> bool:
        """Whether ``obj`` sits at ``target``: xy within the tolerance, yaw within it modulo the symmetry."""
        pose = planar_pose(bench, obj)
        return (math.hypot(pose.x - target.x, pose.y - target.y) <= self.tolerance
                and yaw_difference(pose.yaw, target.yaw, self.symmetry_of(obj)) <= self.yaw_tolerance)

    def matching(self, bench: Workbench) -> dict[int, int]:
        """The most objects at distinct allowed targets: {object index: target index} (augmenting paths)."""
        fits = [[j for j, target in enumerate(self.targets) if self._allowed[i, j]
                 and self.at_target(bench, obj, target)] for i, obj in enumerate(self.objects)]
        owner: dict[int, int] = {}  # target index -> object index

        def assign(i: int, seen: set[int]) -> bool:
            for j in fits[i]:
                if j not in seen:
                    seen.add(j)
                    if j not in owner or assign(owner[j], seen):
                        owner[j] = i
                        return True
            return False

        for i in range(len(self.objects)):
            assign(i, set())
        return {i: j for j, i in owner.items()}

    def pending(self, bench: Workbench) -> list[tuple[SceneObject, Target, float]]:
        """(object, its nearest free allowed target, distance in m) of every unmatched object that has one."""
        matched = self.matching(bench)
        free = [j for j in range(len(self.targets)) if j not in matched.values()]
        pending = []
        for i, obj in enumerate(self.objects):
            if i in matched:
                continue
            pose = planar_pose(bench, obj)
            options = [(math.hypot(self.targets[j].x - pose.x, self.targets[j].y - pose.y), j)
                       for j in free if self._allowed[i, j]]
            if options:
                distance, j = min(options)
                pending.append((obj, self.targets[j], distance))
        return pending


@dataclass
class PoseGoal(Goal):
    """Credit reward / objects for each object matched to a target."""

    def credit(self, bench: Workbench) -> float:
        return self.reward * len(self.matching(bench)) / len(self.objects)


@dataclass
class ZoneGoal(Goal):
    """Credit: reward x the fraction of the objects' sample points inside the zone, a rectangle ``size`` (x, y
    extents in its own frame, m) at ``zone``; the targets only guide the oracle."""

    zone: Target = field(default_factory=lambda: Target(0.0, 0.0))
    size: tuple[float, float] = (0.0, 0.0)

    def credit(self, bench: Workbench) -> float:
        inside = total = 0
        c, s = math.cos(self.zone.yaw), math.sin(self.zone.yaw)
        for obj in self.objects:
            position, orientation = bench.scene.pose(obj)
            rotation = np.array(pybullet.getMatrixFromQuaternion(orientation)).reshape(3, 3)
            points = sample_points(obj.shape) @ rotation.T + position
            dx, dy = points[:, 0] - self.zone.x, points[:, 1] - self.zone.y
            local_x, local_y = c * dx + s * dy, -s * dx + c * dy
            within = (np.abs(local_x) <= self.size[0] / 2) & (np.abs(local_y) <= self.size[1] / 2)
            inside += int(np.count_nonzero(within))
            total += len(points)
        return self.reward * inside / total


def sample_points(shape: Shape) -> np.ndarray:
    """Points spread through the bounding box of each part of ``shape``, in its body frame, (N, 3) metres."""
    steps = np.linspace(0.0, 1.0, _SAMPLES_PER_AXIS)
    lattice = np.stack(np.meshgrid(steps, steps, steps, indexing="ij"), axis=-1).reshape(-1, 3)
    samples = []
    for part in shape.parts:
        corners = part.corner_points()
        low, high = corners.min(axis=0), corners.max(axis=0)
        samples.append(low + lattice * (high - low))
    return np.concatenate(samples)


def footprint_radius(shape: Shape) -> float:
    """The radius (m) of the disc about the body origin that covers the shape seen from above at any yaw."""
    return float(np.linalg.norm(shape.points[:, :2], axis=1).max())


def visible_cells(bench: Workbench, obj: SceneObject, margin: float = _VISIBLE_MARGIN) -> np.ndarray:
    """Map cells [i, j] (K, 2) where the height map shows the top of ``obj``: inside its outline seen from
    above (shrunk by ``margin`` m) and within 1 cm of its top, so not covered by anything else."""
    position, orientation = bench.scene.pose(obj)
    rotation = np.array(pybullet.getMatrixFromQuaternion(orientation)).reshape(3, 3)
    points = obj.shape.points @ rotation.T + position
    outline = ConvexHull(points[:, :2])
    low, high = points[:, :2].min(axis=0), points[:, :2].max(axis=0)
    grid = bench.grid
    (i0, j0), (i1, j1) = grid.clip(*grid.cell_of(low[0], low[1])), grid.clip(*grid.cell_of(high[0], high[1]))
    rows, cols = np.mgrid[i0 : i1 + 1, j0 : j1 + 1]
    xs, ys = grid.cell_center(rows.ravel(), cols.ravel())
    centres = np.stack([xs, ys], axis=1)
    inside = np.all(centres @ outline.equations[:, :2].T + outline.equations[:, 2] <= -margin, axis=1)
    heights = bench.observe().height[rows.ravel(), cols.ravel()]
    on_top = np.abs(heights - points[:, 2].max()) <= _VISIBLE_HEIGHT
    return np.stack([rows.ravel(), cols.ravel()], axis=1)[inside & on_top]


class RavensTask(Task):
    """A Ravens-10 task: pick-and-place with a suction cup on the Ravens workbench, rewarded by partial credit."""

    suite = "ravens"
    primitives = ("pick", "place")
    default_workbench: WorkbenchConfig = RAVENS_WORKBENCH
    partial_credit = True
    #: Ravens runs every test episode to its goal or its max steps: a failed action does not end it.
    failure_cutoff = None
    #: The pick-and-place pairs an episode may take.
    max_steps: int = 10

    def __init__(self) -> None:
        self.goals: list[Goal] = []
        self._met = 0  # goals met so far, in order
        self._total = 0.0  # the total after the last judged action
        self._occupied: list[tuple[float, float, float]] = []  # spawned footprints: x, y, radius (m)
        self._oracle_rng = np.random.default_rng(0)

    # -- what each task provides ------------------------------------------------------------------------------

    def build(self, bench: Workbench) -> list[Goal]:
        """Spawn this episode's fixtures and objects on ``bench`` (with its ``rng``) and return its goals in the
        order they are to be met; their rewards sum to 1."""
        raise NotImplementedError

    # -- spawning -------------------------------------------------------------------------------------------

    def add_object(self, bench: Workbench, shape: Shape, color: tuple[float, float, float]) -> SceneObject | None:
        """A movable ``shape`` on the table at a random free pose; None when there is no room."""
        pose = self.free_pose(bench, footprint_radius(shape))
        if pose is None:
            return None
        return bench.scene.spawn(shape, (pose.x, pose.y, 0.0), (0.0, 0.0, pose.yaw), color)

    def add_fixture(self, bench: Workbench, shape: Shape, color: tuple[float, float, float],
                    collides: bool = True) -> SceneObject | None:
        """A static ``shape`` (never picked) on the table at a random free pose; None when there is no room.
        ``collides=False``: a mark drawn on the table (a goal zone)."""
        pose = self.free_pose(bench, footprint_radius(shape))
        if pose is None:
            return None
        return bench.scene.add_fixture(shape, (pose.x, pose.y, 0.0), (0.0, 0.0, pose.yaw), color, collides)

    def free_pose(
        self, bench: Workbench, radius: float, near: tuple[float, float, float] | None = None
    ) -> Target | None:
        """A random pose whose disc of ``radius`` (m) lies inside the workspace, clear of everything spawned
        this episode, and with ``near`` (x, y, distance in m) its centre within that distance of (x, y); the
        disc is then taken. None when none is found."""
        low, high = bench.config.workspace.inner(radius)
        for _ in range(_FREE_POSE_TRIES):
            x, y = bench.rng.uniform(low, high)
            yaw = float(bench.rng.uniform(0.0, 2 * math.pi))
            if near is not None and math.hypot(x - near[0], y - near[1]) > near[2]:
                continue
            if all(math.hypot(x - ox, y - oy) >= radius + other + _SPAWN_GAP for ox, oy, other in self._occupied):
                self._occupied.append((float(x), float(y), radius))
                return Target(float(x), float(y), yaw)
        return None

    def pick_cells(self, bench: Workbench, obj: SceneObject) -> np.ndarray:
        """Map cells [i, j] (K, 2) the oracle may pick ``obj`` at: its visible top (a task narrows them where
        the suction cup must keep clear of something, e.g. a rod through the object)."""
        return visible_cells(bench, obj)

    # -- Task -----------------------------------------------------------------------------------------------

    def reset(self, bench: Workbench, case: str | None = None) -> str:
        workspace = self.default_workbench.workspace
        if bench.config.workspace != workspace:
            raise RomannetError(
                f"task '{self.name}' needs the Ravens workspace (x {workspace.x[0]}..{workspace.x[1]}, "
                f"y {workspace.y[0]}..{workspace.y[1]} m): use the ravens or ravens-cpu preset"
            )
        if bench.config.gripper != self.default_workbench.gripper:
            raise RomannetError(f"task '{self.name}' needs the {self.default_workbench.gripper} gripper, "
                                f"not the {bench.config.gripper}")
        self._met, self._total = 0, 0.0
        self._oracle_rng = np.random.default_rng([bench.seed, 2])
        self.goals = self._lay_out(bench)
        if abs(sum(goal.reward for goal in self.goals) - 1.0) > 1e-6:
            raise RomannetError(f"task '{self.name}': the rewards of its goals must sum to 1")
        bench.scene.settle()
        if self.progress(bench) > 0:
            raise RomannetError(f"task '{self.name}': an episode must start with no credit")
        return self.name

    def _lay_out(self, bench: Workbench) -> list[Goal]:
        """The episode's goals from :meth:`build`, drawn again on an empty scene while a layout leaves no room (a
        seed whose first draw crowds the table, e.g. many boxes): the draws go on from the seed, so the episode
        stays repeatable."""
        for _ in range(_LAYOUT_TRIES):
            self._occupied = []
            try:
                return self.build(bench)
            except NoRoom as error:
                no_room = error
                bench.clear()
        raise RomannetError(f"{no_room} in {_LAYOUT_TRIES} layouts")

    @property
    def ideal_actions(self) -> int:
        """A pick and a place per object to move."""
        return 2 * sum(len(goal.objects) for goal in self.goals)

    def progress(self, bench: Workbench) -> float:
        """The episode's total: the goals met and the current one's credit, in [0, 1]."""
        return self._evaluate(bench)[1]

    def judge(self, bench: Workbench, outcome: Outcome) -> Judgement:
        """X: a pick holds something, a place raised the total. Goals met now stay met."""
        previous = self._total
        self._met, total = self._evaluate(bench)
        self._total = total
        success = outcome.success if outcome.primitive == "pick" else total > previous + 1e-9
        return Judgement(success, total, done=total > SUCCESS_THRESHOLD)

    def out_of_steps(self, steps: int, picks: int, holding: bool) -> bool:
        """The ``max_steps``-th pick-and-place pair is over: that many picks, and nothing left in the gripper."""
        return picks >= self.max_steps and not holding

    def oracle_goal(self, bench: Workbench) -> Goal:
        """The goal the oracle works towards: the current one (a task narrows it where the order of the places
        matters, e.g. a stack built layer by layer)."""
        return self.goals[min(self._met, len(self.goals) - 1)]

    def oracle(self, bench: Workbench, snap: Snap) -> WorldAction:
        held = bench.held_object()
        goal = self.oracle_goal(bench)
        if held is not None:
            return self._place(bench, held, goal, snap)
        for obj, _, _ in sorted(goal.pending(bench), key=lambda entry: -entry[2]):
            cells = self.pick_cells(bench, obj)
            if len(cells):
                i, j = cells[int(self._oracle_rng.integers(len(cells)))]
                x, y = bench.grid.cell_center(int(i), int(j))
                symmetry = goal.symmetry_of(obj)
                yaw = planar_pose(bench, obj).yaw % symmetry if symmetry > 0 else 0.0
                return snap(WorldAction("pick", x, y, yaw))
        centre = bench.config.workspace.center
        return snap(WorldAction("pick", centre[0], centre[1], 0.0))

    # -- internals ------------------------------------------------------------------------------------------

    def _evaluate(self, bench: Workbench) -> tuple[int, float]:
        """(goals met, total) now, goals met before staying met."""
        met = self._met
        banked = sum(goal.reward for goal in self.goals[:met])
        while met < len(self.goals):
            goal = self.goals[met]
            credit = goal.credit(bench)
            if credit < goal.reward - GOAL_MET_TOLERANCE:
                return met, min(banked + credit, 1.0)
            banked += goal.reward
            met += 1
        return met, 1.0  # every goal met: the rewards sum to 1, exactly so

    def _place(self, bench: Workbench, held: SceneObject, goal: Goal, snap: Snap) -> WorldAction:
        """Place ``held`` at its nearest free target (see :meth:`place_action`)."""
        options = [(distance, target) for obj, target, distance in goal.pending(bench) if obj is held]
        if not options:
            centre = bench.config.workspace.center
            return snap(WorldAction("place", centre[0], centre[1], 0.0))
        target = min(options, key=lambda option: option[0])[1]
        return self.place_action(bench, target, goal.symmetry_of(held), snap)

    def place_action(self, bench: Workbench, target: Target, symmetry: float, snap: Snap) -> WorldAction:
        """The place that lands the held object at ``target`` (``symmetry``: its yaw symmetry, rad): of the
        action grid's rotations that turn it within 2 degrees of the best reachable yaw, the one whose snapped
        cell lands it nearest the target. Of the yaws a symmetric object allows, the one nearest its yaw as it
        was picked is the goal, so the object turns the lesser way round (one of any yaw, ``symmetry`` 0, is put
        down unturned)."""
        offset, relative_yaw = bench.gripper.held_offset()
        # As Ravens's oracle keeps the target's yaw: were the symmetric yaws all goals, the choice between them,
        # and with it the place's cell (the cup grips off the object's centre), would follow which snapped cell
        # lands nearest, sub-cell geometry that no map shows (towers-of-hanoi's places: see docs/findings.md).
        # The yaw as picked, not as held now: parking turns the gripper and the object back by the pick's yaw, and
        # the nearest goal to that would turn the object up to three quarters of a turn (docs/findings.md).
        picked_yaw = bench.gripper.gripped_yaw()
        goal_yaw = picked_yaw + (math.remainder(target.yaw - picked_yaw, symmetry) if symmetry > 0 else 0.0)
        candidates = []
        for degrees in range(360):
            theta = snap(WorldAction("place", target.x, target.y, math.radians(degrees))).theta
            c, s = math.cos(theta), math.sin(theta)
            tool = (target.x - (c * offset[0] - s * offset[1]), target.y - (s * offset[0] + c * offset[1]))
            action = snap(WorldAction("place", tool[0], tool[1], theta))
            landed = (action.x + c * offset[0] - s * offset[1], action.y + s * offset[0] + c * offset[1])
            yaw_error = yaw_difference(theta + relative_yaw, goal_yaw, 2 * math.pi)
            candidates.append((yaw_error, math.hypot(landed[0] - target.x, landed[1] - target.y), action))
        best_yaw = min(candidate[0] for candidate in candidates)
        return min((c for c in candidates if c[0] <= best_yaw + math.radians(2)), key=lambda c: c[1])[2]
