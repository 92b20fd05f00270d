"""Why the picks of trial-and-error evaluations failed, judged on the height map each pick was chosen on.

    python -m benchmarks.diagnostics.pick_failures NAME FOLDER [FOLDER ...] [--trials N]

    python -m benchmarks.diagnostics.pick_failures clutter30-clutter-s0 out/paper/clutter-s0/clutter-30 --trials 10

Trial records hold actions, not maps; so for every evaluation folder (one written by ``romannet evaluate --out
FOLDER`` of a task of the parallel-jaw gripper: clutter removal, the challenging arrangements) this rebuilds the
evaluation's environment from its config.json, resets each trial (the first ``--trials`` N) as the evaluation did
(its seed and case) and replays its recorded actions in order, no policy involved. Before each pick it reads the
height map the pick was chosen on with the gripper's own geometry (sim/grippers.py, sim/workbench.py) at the pick's
yaw theta: the jaws open 0.085 m apart, closing along (cos theta, sin theta); each finger is 0.01 m thick along that
axis and 0.02 m wide across it. A map cell belongs to a region when its centre lies in it. Each pick is the first of

- ``off_object``: no cell between the open fingers (the closing region: within 0.0425 m of the pick's cell centre
  along the closing axis, within 0.01 m of it across) stands above 0.005 m, the lowest height the fingertips go down to
  (the workbench's PICK_FLOOR): the jaws close on nothing;
- ``blocked``: some cell under a finger (0.0425 m to 0.0525 m from the centre along the closing axis, on either side,
  within 0.01 m across) stands above the height the fingertips go down to before closing (the pick cell's height less
  0.03 m, no lower than 0.005 m: the workbench's grasp height): the finger lands on it first. The map cannot tell a
  neighbour from the picked block itself reaching under a finger (one wider than the 0.085 m opening across the
  jaws: a plank grasped along its length); either stops the finger;
- ``clear``: neither.

Beside the map, the simulator's state says which block a pick aimed at: the block a ray straight down through the
pick's point hits first (none: the table), its shape, its width along the closing axis (the spread of its
footprint's hull points projected on that axis) and the pick point's offset from the middle of that spread. For the
``clear`` picks, split by the recorded success: the picks ``too_wide`` (a block wider than the 0.085 m opening
along the closing axis: the fingers land on it) and the median width and |offset| (m); and the picks and failed
picks per shape.

For each class: the picks and the failed picks (their recorded success). Beside them, ``centre_at_table``: the picks
whose own cell stands no higher than 0.005 m, whatever their class (a ``clear`` or ``blocked`` one of them misses
the block it is beside by less than the jaws' reach: the map's coarseness, or a grasp meant to close on a block's
side), and ``not_executed``: picks the state did not allow (nothing to classify).

The replay's fidelity: an action agrees when its success and whether the trial ended there (done, cut off, capped) are
the record's. The physics is meant to be deterministic, so every action should agree; a trial's replay stops at its
first disagreement, whose outcome shows that the states from there on are not the evaluation's, and its picks up to
it (that one included: it was chosen on a state that had agreed so far) are the ones classified. The record says
how many actions were recorded, replayed and agreeing, and where each trial diverged. Heights in metres; the map's
cells are ``resolution_m`` wide. Writes benchmarks/results/pick-failures-NAME.json.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pybullet

from benchmarks.common import RESULTS, write
from benchmarks.diagnostics.failure_causes import read_evaluation
from romannet.envs.manipulation import ManipulationEnv
from romannet.evaluation.factory import make_env
from romannet.evaluation.harness import reset_trial
from romannet.evaluation.records import ActionRecord, TrialRecord, planned_case
from romannet.sim.grippers import ParallelJawGripper
from romannet.sim.heightmap import MapGrid, surface_height
from romannet.sim.workbench import PICK_DEPTH, PICK_FLOOR, Workbench, grasp_height
from romannet.tasks.base import footprint

CLASSES = ("off_object", "blocked", "clear")
#: m from the pick's centre to a finger's inner face, along the closing axis, the jaws open.
INNER_FACE = ParallelJawGripper.max_opening / 2
FINGER_THICKNESS, FINGER_WIDTH = ParallelJawGripper.finger_size[:2]
RAY_TOP = 1.0  # m: where the ray down to a pick's target starts, above any block


class Target(NamedTuple):
    """The block a pick aimed at (the first one straight down through its point): its shape's name, its width
    along the closing axis and the pick's offset from the middle of that width (m)."""

    shape: str
    width: float
    offset: float


class ClassifiedPick(NamedTuple):
    """A pick's class, whether its cell stands at the table, its recorded success and its target (None: the ray
    down hit the table)."""

    name: str
    centre_at_table: bool
    success: bool
    target: Target | None


class PickHeights(NamedTuple):
    """What the height map shows of a pick (m): its cell, the highest cell between the open fingers and under
    either finger, and the fingertips' height when the jaws close."""

    centre: float
    between: float
    fingers: float
    grasp: float


def region_max(height: np.ndarray, grid: MapGrid, x: float, y: float, theta: float,
               along: tuple[float, float]) -> float:
    """The highest cell (m) of ``height`` whose centre lies ``along[0]`` to ``along[1]`` m (that one excluded) from
    (x, y) along the jaws' closing axis at yaw ``theta``, on either side, and within half a finger's width across it
    (0 where no cell's centre does)."""
    reach = along[1] + FINGER_WIDTH  # m: every cell of the region lies within it of (x, y)
    row, col = grid.cell_of(x, y)
    cells = math.ceil(reach / grid.resolution)
    height_cells, width_cells = grid.shape
    rows = np.arange(max(row - cells, 0), min(row + cells + 1, height_cells))
    cols = np.arange(max(col - cells, 0), min(col + cells + 1, width_cells))
    if not rows.size or not cols.size:
        return 0.0
    xs, ys = grid.cell_center(rows[:, None], cols[None, :])
    dx, dy = xs - x, ys - y
    u = np.abs(dx * math.cos(theta) + dy * math.sin(theta))  # along the closing axis
    v = np.abs(-dx * math.sin(theta) + dy * math.cos(theta))  # across it
    inside = (u >= along[0]) & (u < along[1]) & (v <= FINGER_WIDTH / 2)
    window = height[rows[:, None], cols[None, :]]
    return float(window[inside].max()) if inside.any() else 0.0


def pick_heights(height: np.ndarray, grid: MapGrid, x: float, y: float, theta: float) -> PickHeights:
    """The heights of a pick at (x, y) m, yaw ``theta`` rad, on the height map ``height`` of ``grid``."""
    centre = surface_height(height, grid, x, y)  # what the workbench's pick reads there
    return PickHeights(centre=centre, between=region_max(height, grid, x, y, theta, (0.0, INNER_FACE)),
                       fingers=region_max(height, grid, x, y, theta, (INNER_FACE, INNER_FACE + FINGER_THICKNESS)),
                       grasp=grasp_height(centre))


def pick_class(heights: PickHeights) -> str:
    """``off_object``, ``blocked`` or ``clear`` (the module docstring); nothing to close on comes first: a finger
    landing on a neighbour matters only when there is something between the jaws."""
    if heights.between <= PICK_FLOOR:
        return "off_object"
    if heights.fingers > heights.grasp:
        return "blocked"
    return "clear"


def pick_target(bench: Workbench, x: float, y: float, theta: float) -> Target | None:
    """The block straight below (x, y) m, seen along the closing axis at yaw ``theta`` rad (None: the table)."""
    hit = pybullet.rayTest((x, y, RAY_TOP), (x, y, 0.0), physicsClientId=bench.scene.client)[0][0]
    block = next((obj for obj in bench.objects_in_workspace() if obj.body == hit), None)
    if block is None:
        return None
    along = footprint(bench, block) @ np.array([math.cos(theta), math.sin(theta)])
    pick = x * math.cos(theta) + y * math.sin(theta)
    return Target(block.shape.name, float(along.max() - along.min()), float(pick - (along.max() + along.min()) / 2))


@dataclass
class TrialReplay:
    """One trial replayed: its classified picks (class, centre at the table, recorded success), the actions
    replayed and those agreeing with the record, the index of the first that did not (None: none), and the picks
    the state did not allow."""

    picks: list[ClassifiedPick] = field(default_factory=list)
    replayed: int = 0
    agreeing: int = 0
    diverged_at: int | None = None
    not_executed: int = 0


def recorded_end(record: TrialRecord, index: int) -> tuple[bool, bool]:
    """(terminated, truncated) as the record has them after its action ``index``: only its last action ends it."""
    if index < len(record.actions) - 1:
        return False, False
    return record.done, record.cutoff or record.step_cap


def classify_before(env: ManipulationEnv, observation: dict[str, Any], recorded: ActionRecord,
                    replay: TrialReplay) -> None:
    """Classify ``recorded``'s action, if it is a pick the state allows, on the map it was chosen on."""
    action = recorded.action
    if action.primitive != "pick":
        return
    if "pick" not in env.allowed_primitives():
        replay.not_executed += 1
        return
    x, y, theta = env.action_grid.pose(action)  # the pose the step executes (the env's pick span included)
    heights = pick_heights(observation["height"], env.bench.grid, x, y, theta)
    replay.picks.append(ClassifiedPick(pick_class(heights), heights.centre <= PICK_FLOOR, recorded.success,
                                       pick_target(env.bench, x, y, theta)))


def replay_trial(env: ManipulationEnv, record: TrialRecord) -> TrialReplay:
    """Reset ``env`` to ``record``'s trial and replay its actions, classifying its picks, up to the first action
    that does not agree with the record, on the split the record names (the default one for a record that names
    none: clutter removal and the arrangements draw their training and test trials alike)."""
    observation, _ = reset_trial(env, planned_case(record), record.seed, record.split or "train")
    replay = TrialReplay()
    for index, recorded in enumerate(record.actions):
        classify_before(env, observation, recorded, replay)
        observation, _, terminated, truncated, info = env.step(recorded.action)
        replay.replayed += 1
        if (bool(info["sub_task_success"]), terminated, truncated) != (recorded.success, *recorded_end(record, index)):
            replay.diverged_at = index
            break
        replay.agreeing += 1
    return replay


def tally(replays: list[TrialReplay]) -> dict[str, Any]:
    """The pick counts of the module docstring over ``replays``."""
    picks = [pick for replay in replays for pick in replay.picks]

    def count(chosen: list[ClassifiedPick]) -> dict[str, int]:
        return {"picks": len(chosen), "failed": sum(not pick.success for pick in chosen)}

    return {"picks": len(picks), "classes": {name: count([p for p in picks if p.name == name]) for name in CLASSES},
            "centre_at_table": count([p for p in picks if p.centre_at_table]),
            "clear_targets": clear_targets([p for p in picks if p.name == "clear"]),
            "not_executed": sum(replay.not_executed for replay in replays)}


def clear_targets(picks: list[ClassifiedPick]) -> dict[str, Any]:
    """What the ``clear`` picks aimed at (the module docstring), split by their recorded success."""
    def summary(chosen: list[ClassifiedPick]) -> dict[str, Any]:
        aimed = [p.target for p in chosen if p.target is not None]
        return {"picks": len(chosen), "at_the_table": len(chosen) - len(aimed),
                "too_wide": sum(t.width > ParallelJawGripper.max_opening for t in aimed),
                "median_width_m": round(float(np.median([t.width for t in aimed])), 4) if aimed else None,
                "median_abs_offset_m": round(float(np.median([abs(t.offset) for t in aimed])), 4) if aimed else None}

    by_shape: dict[str, list[ClassifiedPick]] = {}
    for pick in picks:
        if pick.target is not None:
            by_shape.setdefault(pick.target.shape, []).append(pick)
    return {"succeeded": summary([p for p in picks if p.success]),
            "failed": summary([p for p in picks if not p.success]),
            "by_shape": {shape: {"picks": len(chosen), "failed": sum(not p.success for p in chosen)}
                         for shape, chosen in sorted(by_shape.items())}}


def fidelity(records: list[TrialRecord], replays: list[TrialReplay]) -> dict[str, Any]:
    """How faithfully ``replays`` followed ``records``: actions recorded, replayed and agreeing, their agreement
    (agreeing / replayed) and the first divergence of each trial that diverged (its seed and action index)."""
    replayed, agreeing = sum(r.replayed for r in replays), sum(r.agreeing for r in replays)
    return {"actions_recorded": sum(len(t.actions) for t in records), "actions_replayed": replayed,
            "actions_agreeing": agreeing, "agreement": round(agreeing / replayed, 4) if replayed else None,
            "trials_diverged": [{"seed": t.seed, "action": r.diverged_at}
                                for t, r in zip(records, replays, strict=True) if r.diverged_at is not None]}


def folder_pick_failures(folder: Path, trials: int | None = None) -> dict[str, Any]:
    """The pick counts and the replay's fidelity of one evaluation folder's first ``trials`` trials (None: all)."""
    config, records = read_evaluation(folder)
    if config.sim.gripper != "parallel-jaw":
        raise SystemExit(f"{folder}: an evaluation with the {config.sim.gripper} gripper; the classes are the "
                         "parallel-jaw gripper's")
    records = records[:trials]
    env = make_env(config.task, config.sim, config.env)
    try:
        replays = []
        for record in records:
            replays.append(replay_trial(env, record))
            print(f"{folder} seed {record.seed}: {replays[-1].agreeing}/{len(record.actions)} actions agree",
                  flush=True)
        grid = env.bench.grid
    finally:
        env.close()
    return {"task": config.task.name, "trials": len(records), "map_shape": list(grid.shape),
            "resolution_m": grid.resolution, "replay": fidelity(records, replays), **tally(replays)}


def shown(folder: Path) -> str:
    """The folder's name for the record: as given when relative, an absolute one relative to the working folder."""
    return os.path.relpath(folder) if folder.is_absolute() else str(folder)


def main(argv: list[str] | None = None, results: Path = RESULTS) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("name", help="the record's name: benchmarks/results/pick-failures-NAME.json")
    parser.add_argument("folders", nargs="+", type=Path, help="evaluation folders (romannet evaluate --out)")
    parser.add_argument("--trials", type=int, help="replay each folder's first N trials (default: all)")
    args = parser.parse_args(argv)
    if args.trials is not None and args.trials < 1:
        parser.error("--trials must be >= 1")
    folders = {shown(folder): folder_pick_failures(folder, args.trials) for folder in args.folders}
    for folder, counts in folders.items():
        print(folder, json.dumps(counts))
    geometry = {"opening_m": ParallelJawGripper.max_opening, "finger_thickness_m": FINGER_THICKNESS,
                "finger_width_m": FINGER_WIDTH, "table_m": PICK_FLOOR, "pick_depth_m": PICK_DEPTH}
    path = write(f"pick-failures-{args.name}", {"trials_limit": args.trials, "gripper": geometry,
                                                "folders": folders}, results)
    print(f"written to {path}")
    return path


if __name__ == "__main__":
    main()
