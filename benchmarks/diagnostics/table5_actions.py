"""What the Table V cells' policies did, action by action, from their evaluations' trial records.

    python -m benchmarks.diagnostics.table5_actions [--edge 5]

For every recorded cell (the trials.jsonl of its last checkpoint's evaluation, out/table5/L/T-demosN-itI, written by
`python -m benchmarks.experiments.table5 run`): how its 100 test episodes ended (goal reached, the 10-failure
cutoff, the step cap); its picks, how many succeeded, the failed ones within ``--edge`` cells of the map's edge, and
the success of each episode's first, second and third pick; its places, how many raised the episode's total reward
and how many lay within ``--edge`` cells of the edge; the actions that repeat the episode's previous one exactly
(primitive, rotation and cell), and the episodes whose last 5 actions are one; its pushes, and how many started
within ``--edge`` cells of the edge. The map's shape comes from the evaluation's saved configuration. Beside them,
the training's final loss: the mean over its last 100 iterations (runs/table5/L/T-demosN/log.jsonl), in all and per
network; and how many distinct cells its places chose, and how many places fell on the three commonest. Writes
benchmarks/results/table5-actions.json, the source of the action counts quoted in the findings (docs/findings.md),
each cell under L/T-demosN. A cell whose evaluation folder is not on this machine (a run made elsewhere) keeps the
counts that file already holds for it; one with neither is an error.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path
from typing import Any

from benchmarks.common import RESULTS, read_log, write
from benchmarks.diagnostics.pick_diagnostic import edge_distance
from benchmarks.experiments import table5
from romannet.config import load_config
from romannet.evaluation.records import ActionRecord, TrialRecord, read_trials
from romannet.sim.heightmap import MapGrid


def cell_actions(trials: list[TrialRecord], shape: tuple[int, int], edge: int) -> dict[str, Any]:
    """The action counts of one cell's trials on a (H, W) map."""
    picks = [a for t in trials for a in t.actions if a.action.primitive == "pick"]
    pushes = [a for t in trials for a in t.actions if a.action.primitive == "push"]
    places = [a for t in trials for a in t.actions if a.action.primitive == "place"]
    raised = 0
    for trial in trials:
        total = 0.0
        for action in trial.actions:
            raised += action.primitive == "place" and action.progress > total
            total = action.progress
    nth_pick = [[a.success for a in t.actions if a.action.primitive == "pick"] for t in trials]
    chosen = [[(a.action.primitive, *a.action.cell) for a in t.actions] for t in trials]
    place_cells = Counter((a.action.row, a.action.col) for a in places)

    def at_edge(record: ActionRecord) -> bool:
        return edge_distance(record.action.row, record.action.col, shape) <= edge

    return {
        "episodes": len(trials),
        "done": sum(t.done for t in trials), "cutoff": sum(t.cutoff for t in trials),
        "step_cap": sum(t.step_cap for t in trials),
        "picks": len(picks), "successful_picks": sum(a.success for a in picks),
        "failed_picks_at_edge": sum(not a.success and at_edge(a) for a in picks),
        "pick_success_by_index": [
            {"index": k + 1, "picks": sum(len(p) > k for p in nth_pick), "successful": sum(p[k] for p in nth_pick
                                                                                           if len(p) > k)}
            for k in range(3)],
        "places": len(places), "places_that_raised_reward": raised,
        "places_at_edge": sum(at_edge(a) for a in places),
        "distinct_place_cells": len(place_cells),
        "places_on_3_commonest_cells": sum(count for _, count in place_cells.most_common(3)),
        "repeated_actions": sum(c[k] == c[k - 1] for c in chosen for k in range(1, len(c))),
        "episodes_ending_in_5_repeats": sum(len(c) >= 5 and len(set(c[-5:])) == 1 for c in chosen),
        "pushes": len(pushes), "pushes_at_edge": sum(at_edge(a) for a in pushes),
    }


def final_losses(log: list[dict[str, Any]], last: int = 100) -> dict[str, float]:
    """The mean, over a training log's ``last`` rows, of its total loss ("loss") and of each network's ("pick",
    "place" or "push"), in nats."""
    rows = log[-last:]
    keys = [key for key in rows[0] if key.endswith("loss")]
    return {key.removesuffix("_loss"): round(sum(row[key] for row in rows) / len(rows), 2) for key in keys}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--edge", type=int, default=5, help="cells from the map's edge that count as at the edge")
    args = parser.parse_args()
    recorded = RESULTS / "table5-actions.json"
    kept = json.loads(recorded.read_text())["results"]["cells"] if recorded.exists() else {}
    cells = {}
    records = (table5.record_path(learner, task, n) for learner in table5.LEARNERS for task in table5.TASKS
               for n in table5.DEMOS)
    for record in (path for path in records if path.exists()):  # the recorded cells: their evaluations are over
        cell = json.loads(record.read_text())["results"]
        name, folder = f"{cell['learner']}/{cell['task']}-demos{cell['demos']}", Path(cell["evaluation_dir"])
        if not (folder / "trials.jsonl").exists():
            if name not in kept:
                raise SystemExit(f"{record.name}: its evaluation {folder}/trials.jsonl is missing and "
                                 f"{recorded.name} holds no counts for it")
            cells[name] = kept[name]
            continue
        sim = load_config(str(folder / "config.json")).sim
        shape = MapGrid(sim.heightmap.resolution, sim.workspace).shape
        losses = final_losses(read_log(Path(cell["run_dir"])))
        cells[name] = {"map_shape": list(shape), "final_training_loss": losses.pop("loss"),
                       "final_network_losses": losses,
                       **cell_actions(read_trials(folder / "trials.jsonl"), shape, args.edge)}
        print(name, json.dumps(cells[name]))
    write("table5-actions", {"edge_cells": args.edge, "cells": cells})


if __name__ == "__main__":
    main()
