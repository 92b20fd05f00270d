"""Which object each pick of a Ravens evaluation took and where each place put it, against what the oracle would
have done in that state, from the evaluation's trial records replayed.

    python -m benchmarks.diagnostics.ravens_decisions NAME FOLDER [FOLDER ...] [--split train] [--trials N]

    romannet evaluate --task towers-of-hanoi --policy RUN --runs 30 --seed 2 --seed-step 2 --split train --out F
    python -m benchmarks.diagnostics.ravens_decisions toh10 F

A trial's recorded actions, replayed from its reset, meet the states its policy met (``reset_trial``); each replayed
action's sub-task success and task progress are checked against the record, and a trial whose replay departs from it
counts as ``diverged`` from that action on. Before each pick, the oracle's current goal (``oracle_goal``) names the
objects it would pick (its pending ones); the pick is ``failed`` (nothing held), of an ``oracle_object`` or of an
``other_object``. A failed pick's distance (mm) to the nearest cell centre where the oracle would pick one of
those objects (``RavensTask.pick_cells``) is counted (``failed_pick_mm_from_oracle_cells_min_and_quartiles``: a few
mm is a pick just off where the gripper holds, as a towers-of-hanoi pick whose cup meets the rod), so is its
distance to the nearest of those objects' centres (``failed_pick_mm_from_oracle_objects_min_and_quartiles``: about 0 is
a pick at the middle of the object, a towers-of-hanoi disk's hole with its rod), and a failed pick
at the point of the failed pick just before it counts as ``repeated_failed_picks`` (a state that did not change gets
the same decision); each failed pick that is not such a repeat counts the shape of the nearest of those objects
(``failed_picks_nearest_shape``: which shapes the picks fail on, a kit's frame with a hole at its middle). Each
place of an oracle object either ``raised`` the task's reward, or ``at_target`` left the object matched to an
allowed target without raising it, or missed: its distance (mm) to the nearest free allowed target is counted
(``missed_mm_min_and_quartiles``: the least and the quartiles), and where it left the object (``missed_where``):
``near_allowed_target``, within ``NEAR_TARGET_M`` of such a target (close, but off by more than the goal's tolerance
or its yaw), ``at_other_target``, within it of a target the object may not take (a kit's slot of another kind: the
place found a target but not the one that fits), or ``elsewhere``. Places of other objects count as
``other_object``. Pushes are counted only; ``mean_reward`` is the trials' mean final progress (the Ravens partial-
credit total). Each trial is reset on the split its record names (``romannet evaluate --split``: a split draws its
own scenes, assembling-kits' test shapes); ``--split`` gives it for records written before trials kept theirs.
Writes benchmarks/results/ravens-decisions-NAME.json.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import write
from benchmarks.diagnostics.failure_causes import read_evaluation
from romannet.evaluation.factory import make_env
from romannet.evaluation.harness import reset_trial
from romannet.evaluation.metrics import mean_reward
from romannet.evaluation.records import TrialRecord
from romannet.sim.scene import SceneObject
from romannet.tasks.ravens.base import Goal, RavensTask, planar_pose

#: Progress read back differently from the record by more than this counts as a departure from it.
PROGRESS_TOLERANCE = 1e-6
#: A missed place that leaves its object this near a target (m) counts as at that target: twice the Ravens pose
#: goals' 0.01 m, and well under the 0.09 m between a kit's slots.
NEAR_TARGET_M = 0.02


def replay_decisions(env: Any, trials: list[TrialRecord], split: str) -> dict[str, Any]:
    """The counts of the module docstring over ``trials`` replayed in ``env`` (a Ravens task's environment), each
    on its recorded split, or on ``split`` where its record has none."""
    task = env.task
    if not isinstance(task, RavensTask):
        raise SystemExit(f"{task.name} is not a Ravens task: its oracle has no goals to compare picks with")
    picks = {"failed": 0, "oracle_object": 0, "other_object": 0}
    places = {"raised": 0, "at_target": 0, "missed": 0, "other_object": 0}
    missed_mm: list[float] = []
    missed_where = {"near_allowed_target": 0, "at_other_target": 0, "elsewhere": 0}
    failed_pick_mm: list[float] = []
    failed_pick_centre_mm: list[float] = []
    failed_shapes: dict[str, int] = {}
    pushes = diverged = repeated = 0
    for trial in trials:
        reset_trial(env, trial.case, trial.seed, trial.split or split)
        progress = task.progress(env.bench)
        wanted: set[int] = set()
        last_failed: tuple[float, float] | None = None
        for record in trial.actions:
            bench = env.bench
            held = bench.held_object()
            goal = task.oracle_goal(bench)
            if record.action.primitive == "pick":
                pending = [obj for obj, _, _ in goal.pending(bench)]
                wanted = {obj.body for obj in pending}
                oracle_cells = [task.pick_cells(bench, obj) for obj in pending]
                centres = [planar_pose(bench, obj) for obj in pending]
            _, _, _, _, info = env.step(record.action)
            if (bool(info["sub_task_success"]) != record.success
                    or abs(float(info["progress"]) - record.progress) > PROGRESS_TOLERANCE):
                diverged += 1
                break
            if record.action.primitive == "push":
                pushes += 1
            elif record.action.primitive == "pick":
                taken = bench.held_object()
                picks["failed" if taken is None else "oracle_object" if taken.body in wanted else "other_object"] += 1
                point = (record.x, record.y)
                if taken is None:
                    repeated += point == last_failed
                    cells = np.concatenate([np.zeros((0, 2), int), *oracle_cells])
                    if len(cells):
                        xs, ys = bench.grid.cell_center(cells[:, 0], cells[:, 1])
                        failed_pick_mm.append(1000 * float(np.hypot(xs - point[0], ys - point[1]).min()))
                    if centres:
                        distances = [float(np.hypot(c.x - point[0], c.y - point[1])) for c in centres]
                        failed_pick_centre_mm.append(1000 * min(distances))
                        if point != last_failed:
                            name = pending[int(np.argmin(distances))].shape.name
                            failed_shapes[name] = failed_shapes.get(name, 0) + 1
                last_failed = point if taken is None else None
            elif held is not None:
                if held.body not in wanted:
                    places["other_object"] += 1
                elif record.progress > progress + PROGRESS_TOLERANCE:
                    places["raised"] += 1
                else:
                    left = [distance for obj, _, distance in goal.pending(bench) if obj.body == held.body]
                    if left:
                        places["missed"] += 1
                        missed_mm.append(1000 * left[0])
                        missed_where[_where_missed(goal, bench, held, left[0])] += 1
                    else:
                        places["at_target"] += 1
            progress = record.progress
    return {"trials": len(trials), "mean_reward": mean_reward(trials) if trials else None,
            "diverged": diverged, "picks": picks, "places": places,
            "missed_mm_min_and_quartiles": _min_and_quartiles(missed_mm), "missed_where": missed_where,
            "failed_pick_mm_from_oracle_cells_min_and_quartiles": _min_and_quartiles(failed_pick_mm),
            "failed_pick_mm_from_oracle_objects_min_and_quartiles": _min_and_quartiles(failed_pick_centre_mm),
            "repeated_failed_picks": int(repeated),
            "failed_picks_nearest_shape": dict(sorted(failed_shapes.items())), "pushes": pushes}


def _where_missed(goal: Goal, bench: Any, obj: SceneObject, allowed_m: float) -> str:
    """Where a missed place left ``obj``, one of ``goal``'s objects, ``allowed_m`` (m) from the nearest free target
    it may take: the ``missed_where`` key of the module docstring."""
    if allowed_m <= NEAR_TARGET_M:
        return "near_allowed_target"
    if goal.allowed is not None:
        i = goal.objects.index(obj)
        pose = planar_pose(bench, obj)
        if any(not goal.allowed[i][j] and math.hypot(target.x - pose.x, target.y - pose.y) <= NEAR_TARGET_M
               for j, target in enumerate(goal.targets)):
            return "at_other_target"
    return "elsewhere"


def _min_and_quartiles(values: list[float]) -> list[float] | None:
    return np.percentile(values, [0, 25, 50, 75]).round(1).tolist() if values else None


def folder_decisions(folder: Path, split: str, limit: int | None) -> dict[str, Any]:
    """The counts of one evaluation folder's first ``limit`` trials (all with None)."""
    config, trials = read_evaluation(folder)
    trials = trials[:limit]
    splits = sorted({trial.split or split for trial in trials})
    env = make_env(config.task, config.sim, config.env)
    try:
        return {"task": config.task.name, "split": ", ".join(splits), **replay_decisions(env, trials, split)}
    finally:
        env.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("name", help="the record's name: benchmarks/results/ravens-decisions-NAME.json")
    parser.add_argument("folders", nargs="+", type=Path, help="evaluation folders (romannet evaluate --out)")
    parser.add_argument("--split", choices=("train", "test"), default="train",
                        help="the split of trials whose records do not name theirs (romannet evaluate --split)")
    parser.add_argument("--trials", type=int, default=None, help="replay only each folder's first N trials")
    args = parser.parse_args()
    folders = {str(folder): folder_decisions(folder, args.split, args.trials) for folder in args.folders}
    for folder, counts in folders.items():
        print(folder, json.dumps(counts))
    print(f"written to {write(f'ravens-decisions-{args.name}', {'folders': folders})}")


if __name__ == "__main__":
    main()
