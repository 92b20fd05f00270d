"""Why the trials of trial-and-error evaluations failed, counted from their trial records.

    python -m benchmarks.diagnostics.failure_causes NAME FOLDER [FOLDER ...] [--edge 3] [--radius 3]

    python -m benchmarks.diagnostics.failure_causes probe-clutter30 \
        out/probes/mask-zero-offset1/clutter-30 out/probes/mask-zero-offset1-memory/clutter-30

For every evaluation folder (one written by ``romannet evaluate --out FOLDER``): how its trials ended (goal reached,
the failure cutoff, the step cap); each primitive's actions and failures; and, of the failed actions, those that
repeat the trial's previous action exactly (primitive, rotation and cell, the previous one failed too), those
within ``--radius`` cells of an earlier failure of the same primitive and rotation since the trial's last success
(near repeats, the exact ones included), those within ``--edge`` cells of the map's edge, and those that were
exploring choices. Beside them, the pushes per trial in the completed trials and in the others: a policy that fails
for lack of pushing pushes little in the trials it does not complete. The map's shape comes from the evaluation's
saved configuration. Writes benchmarks/results/failure-causes-NAME.json, the source of the counts quoted in the
findings (docs/findings.md).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from benchmarks.common import write
from benchmarks.diagnostics.pick_diagnostic import edge_distance
from romannet.config import RunConfig, load_config
from romannet.evaluation.records import TRIALS_NAME, TrialRecord, read_trials
from romannet.sim import PRIMITIVES
from romannet.sim.heightmap import MapGrid


def near_repeats(trial: TrialRecord, radius: int) -> list[bool]:
    """For each action of ``trial``: whether it failed within ``radius`` cells (Chebyshev distance) of a failure of
    the same primitive and rotation since the trial's last success."""
    marks, failures = [], []
    for record in trial.actions:
        action = record.action
        near = any(primitive == action.primitive and rotation == action.rotation
                   and max(abs(row - action.row), abs(col - action.col)) <= radius
                   for primitive, rotation, row, col in failures)
        marks.append(not record.success and near)
        failures = [] if record.success else [*failures, (action.primitive, *action.cell)]
    return marks


def failure_causes(trials: list[TrialRecord], shape: tuple[int, int], edge: int, radius: int) -> dict[str, Any]:
    """The counts of the module docstring for the trials of one evaluation on a (H, W) map."""
    counts: dict[str, Any] = {"trials": len(trials), "done": sum(t.done for t in trials),
                              "cutoff": sum(t.cutoff for t in trials), "step_cap": sum(t.step_cap for t in trials)}
    failed = {"repeat": 0, "near_repeat": 0, "at_edge": 0, "explored": 0}
    by_primitive = {p: {"actions": 0, "failed": 0, "failed_repeat": 0, "failed_near_repeat": 0, "failed_at_edge": 0}
                    for p in PRIMITIVES}
    for trial in trials:
        previous = None
        for record, near in zip(trial.actions, near_repeats(trial, radius), strict=True):
            action = record.action
            tally = by_primitive[action.primitive]
            tally["actions"] += 1
            if not record.success:
                causes = {"repeat": previous is not None and not previous.success and previous.action == action,
                          "near_repeat": near, "at_edge": edge_distance(action.row, action.col, shape) <= edge,
                          "explored": record.explored}
                tally["failed"] += 1
                for cause, present in causes.items():
                    failed[cause] += present
                    if cause != "explored":
                        tally[f"failed_{cause}"] += present
            previous = record
    counts["failed_actions"] = sum(tally["failed"] for tally in by_primitive.values())
    counts["failed"] = failed
    counts["by_primitive"] = by_primitive

    def pushes_per_trial(group: list[TrialRecord]) -> float | None:
        pushes = [sum(a.action.primitive == "push" for a in t.actions) for t in group]
        return round(sum(pushes) / len(pushes), 2) if pushes else None

    counts["pushes_per_completed_trial"] = pushes_per_trial([t for t in trials if t.done])
    counts["pushes_per_other_trial"] = pushes_per_trial([t for t in trials if not t.done])
    return counts


def read_evaluation(folder: Path) -> tuple[RunConfig, list[TrialRecord]]:
    """The saved configuration and the trial records of an evaluation folder (``romannet evaluate --out``)."""
    for name in (TRIALS_NAME, "config.json"):
        if not (folder / name).exists():
            raise SystemExit(f"{folder}: no {name}; give the --out folder of a `romannet evaluate`")
    return load_config(str(folder / "config.json")), read_trials(folder / TRIALS_NAME)


def folder_causes(folder: Path, edge: int, radius: int) -> dict[str, Any]:
    """The counts of one evaluation folder (its ``trials.jsonl`` and ``config.json``)."""
    config, trials = read_evaluation(folder)
    shape = MapGrid(config.sim.heightmap.resolution, config.sim.workspace).shape
    return {"map_shape": list(shape), **failure_causes(trials, shape, edge, radius)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("name", help="the record's name: benchmarks/results/failure-causes-NAME.json")
    parser.add_argument("folders", nargs="+", type=Path, help="evaluation folders (romannet evaluate --out)")
    parser.add_argument("--edge", type=int, default=3, help="cells from the map's edge that count as at the edge")
    parser.add_argument("--radius", type=int, default=3, help="cells within which a failure counts as a near repeat")
    args = parser.parse_args()
    folders = {str(folder): folder_causes(folder, args.edge, args.radius) for folder in args.folders}
    for folder, counts in folders.items():
        print(folder, json.dumps(counts))
    path = write(f"failure-causes-{args.name}", {"edge_cells": args.edge, "radius_cells": args.radius,
                                                 "folders": folders})
    print(f"written to {path}")


if __name__ == "__main__":
    main()
