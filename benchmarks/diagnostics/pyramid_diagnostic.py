"""What a stack-block-pyramid cell's first pick and place do, on its evaluation's test episodes.

    python -m benchmarks.diagnostics.pyramid_diagnostic --demos 1 [--learner pac-romannet] [--episodes 20]

For the first ``--episodes`` trials of a Table V cell's evaluation (its last checkpoint's,
out/table5/LEARNER/stack-block-pyramid-demosN-itI/trials.jsonl): the
trial's scene is reset from its seed (test split, as the evaluation reset it) and its first pick and place are
replayed (and checked to reach the evaluation's total). Reported per trial: the row of the pyramid the picked block
belongs to (bottom, middle, top; the bottom row is to be built first), and where the place left it: its distance (m)
to the nearest place of the bottom row and of its own row, and its yaw error at that bottom place (degrees, modulo
the cube's quarter turn), against the 0.01 m and 15 degrees a place must meet. Writes
benchmarks/results/pyramid-diagnostic-LEARNER-N.json.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from benchmarks.common import write
from benchmarks.experiments import table5
from romannet.config import load_config
from romannet.evaluation.factory import make_env
from romannet.evaluation.records import read_trials
from romannet.sim import PRIMITIVES
from romannet.tasks.ravens.base import Target, planar_pose, yaw_difference

ROWS = ("bottom", "middle", "top")


def nearest(pose: Target, targets: list[Target]) -> tuple[float, Target]:
    """The target nearest to ``pose`` in xy, after its distance (m)."""
    return min(((math.hypot(pose.x - t.x, pose.y - t.y), t) for t in targets), key=lambda pair: pair[0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--demos", type=int, required=True, help="the cell: demonstrations it learned from")
    parser.add_argument("--learner", choices=table5.LEARNERS, default="pac-romannet")
    parser.add_argument("--episodes", type=int, default=20, help="the first this many test trials")
    args = parser.parse_args()
    out = table5.last_evaluation_dir(args.learner, "stack-block-pyramid", args.demos)
    config = load_config(str(out / "config.json"))
    env = make_env(config.task, config.sim, config.env)
    trials = []
    for trial in read_trials(out / "trials.jsonl")[: args.episodes]:
        env.reset(seed=trial.seed, options={"mode": "test"})
        goals = env.task.goals
        blocks = [(row, block) for row, goal in zip(ROWS, goals, strict=True) for block in goal.objects]
        pick, place = trial.actions[0], trial.actions[1]
        starts = [planar_pose(env.bench, block) for _, block in blocks]
        row, block = blocks[int(np.argmin([math.hypot(pick.x - p.x, pick.y - p.y) for p in starts]))]
        for action in (pick, place):
            *_, info = env.step(np.array([PRIMITIVES.index(action.primitive), action.rotation, action.row, action.col]))
        if abs(info["progress"] - place.progress) > 1e-9:  # the simulation is deterministic: a replay must agree
            raise SystemExit(f"seed {trial.seed}: the replay's total {info['progress']} is not the evaluation's "
                             f"{place.progress}")
        pose = planar_pose(env.bench, block)
        (bottom_distance, bottom), (own_distance, _) = (nearest(pose, goals[k].targets) for k in (0, ROWS.index(row)))
        trials.append({
            "seed": trial.seed, "picked_row": row, "pick_held": pick.success,
            "distance_to_bottom_place_m": round(bottom_distance, 4),
            "distance_to_own_row_place_m": round(own_distance, 4),
            "yaw_error_deg": round(math.degrees(yaw_difference(pose.yaw, bottom.yaw, math.pi / 2)), 1),
            "place_raised_reward": place.progress > 0,
        })
    env.close()
    distances = [t["distance_to_bottom_place_m"] for t in trials]
    summary = {
        "episodes": len(trials),
        "first_picks_by_row": {row: sum(t["picked_row"] == row for t in trials) for row in ROWS},
        "median_distance_to_bottom_place_m": float(np.median(distances)),
        "median_distance_to_own_row_place_m": float(np.median([t["distance_to_own_row_place_m"] for t in trials])),
        "within_0.01_m": sum(d <= 0.01 for d in distances),
        "within_15_deg": sum(t["yaw_error_deg"] <= 15 for t in trials),
    }
    print(summary)
    write(f"pyramid-diagnostic-{args.learner}-{args.demos}",
          {"learner": args.learner, "demos": args.demos, **summary, "trials": trials})


if __name__ == "__main__":
    main()
