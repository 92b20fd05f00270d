"""The learner must learn: train on block stacking to height 2 at the CPU preset (1,500 iterations), evaluate the
greedy policy and the random policy over 30 runs each, and compare.

    python -m benchmarks.experiments.learning_check [--run runs/stack2-learning-check] [--skip-training] [--actors N]

Pass: the learned policy's pick success and completion both at least twice the random policy's.
Writes benchmarks/results/learning-check.json and the learning curve (learning-check-curve.png / .json).
With ``--actors N`` (N > 1) the training collects its experience in N Ray actors (``romannet train --actors N``),
and every name gains ``-actorsN`` (the run folder, the results, the curve).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import time
from pathlib import Path

from benchmarks.common import write

TRAIN = ["romannet", "train", "--task", "block-stacking", "--goal-height", "2", "--preset", "cpu",
         "--iterations", "1500", "--seed", "0", "--set", "learning.learning_rate=0.001"]


def evaluate(policy: str, out: Path) -> dict:
    command = ["romannet", "evaluate", "--task", "block-stacking", "--goal-height", "2", "--policy", policy,
               "--runs", "30", "--seed", "0", "--preset", "cpu", "--out", str(out), "--json", "--overwrite"]
    metrics = json.loads(subprocess.run(command, check=True, capture_output=True, text=True).stdout)
    return {"command": " ".join(command), **{k: metrics[k] for k in ("completion_rate", "pick_success_rate",
                                                                       "action_efficiency")}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, help="the run folder (default runs/stack2-learning-check[-actorsN])")
    parser.add_argument("--skip-training", action="store_true", help="evaluate an existing --run")
    parser.add_argument("--actors", type=int, default=1, help="train with this many Ray actors (default 1: no Ray)")
    args = parser.parse_args()
    name = "learning-check" + (f"-actors{args.actors}" if args.actors > 1 else "")
    args.run = args.run or Path("runs") / f"stack2-{name}"
    train_command = [*TRAIN, "--out", str(args.run), *(["--actors", str(args.actors)] if args.actors > 1 else [])]
    started = time.perf_counter()
    if not args.skip_training:
        subprocess.run(train_command, check=True)
    if args.skip_training:  # the run's own files: config.json is written first, the last checkpoint last
        latest = (args.run / "checkpoints" / "latest").read_text().strip()
        training_s = (args.run / "checkpoints" / latest).stat().st_mtime - (args.run / "config.json").stat().st_mtime
    else:
        training_s = time.perf_counter() - started
    learned = evaluate(str(args.run), Path("out") / name / "learned")
    random = evaluate("random", Path("out") / name / "random")
    ratio = {k: (learned[k] / random[k] if random[k] else None) for k in ("completion_rate", "pick_success_rate")}
    passed = all(learned[k] >= 2 * random[k] and learned[k] > 0 for k in ("completion_rate", "pick_success_rate"))
    results = {"train_command": " ".join(train_command), "training_wall_time_s": training_s,
               "learned": learned, "random": random, "ratio_learned_over_random": ratio, "passed": passed}
    print(json.dumps(results, indent=2))
    write(name, results)
    subprocess.run(["python", "-m", "benchmarks.diagnostics.learning_curve", str(args.run),
                    "--name", f"{name}-curve"], check=True)


if __name__ == "__main__":
    main()
