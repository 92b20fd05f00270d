"""A Table V cell trained longer: its run continued to more iterations, each length evaluated on training seeds.

    python -m benchmarks.experiments.table5_budget --task towers-of-hanoi --demos 10 --iterations 20000 40000 \
        [--learner pac-romannet]

The cell's run (runs/table5/LEARNER/T-demosN, stopped at its budget, I iterations) is copied to
runs/budget/LEARNER/T-demosN-itI; each longer length copies the one before it and continues it (`romannet
train-demos --task T --out runs/budget/LEARNER/T-demosN-itK --resume --iterations K`, no time limit; Adam's step size
is constant, so this is the run a larger budget would have made). Every length is evaluated on 30 training seeds
(`romannet evaluate --task T --policy runs/budget/LEARNER/T-demosN-itK --runs 30 --seed 2 --seed-step 2 --split
train --out out/budget/LEARNER/T-demosN-itK --resume`), never on the test seeds the table reports. Recorded per
length: the mean reward, the picks and those that held an object, and the loss over the last 100 iterations (in
all and per network); for the longest, each demonstration's mean loss per network over its last 500 iterations (an
unevenly fitted demonstration would show there). Writes benchmarks/results/table5-budget-LEARNER-T-N.json.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
from collections import defaultdict
from pathlib import Path

from benchmarks.common import read_log, write
from benchmarks.diagnostics.table5_actions import final_losses
from benchmarks.experiments import table5
from romannet.evaluation.records import read_trials
from romannet.learning.checkpoint import checkpoint_iteration

RUNS, OUT = Path("runs/budget"), Path("out/budget")
TRAIN_SEEDS = ["--runs", "30", "--seed", "2", "--seed-step", "2", "--split", "train"]


def per_demonstration_losses(log: list[dict], last: int = 500) -> dict[str, dict[str, float]]:
    """Over a log's ``last`` rows: the lowest and highest of the demonstrations' mean loss, per network (nats)."""
    sums: dict[str, dict[int, list[float]]] = defaultdict(lambda: defaultdict(list))
    for row in log[-last:]:
        episode = row["samples"][0][0]
        for key in row:
            if key.endswith("_loss"):
                sums[key.removesuffix("_loss")][episode].append(row[key])
    return {network: {"lowest": round(min(sum(v) / len(v) for v in by.values()), 2),
                      "highest": round(max(sum(v) / len(v) for v in by.values()), 2), "demonstrations": len(by)}
            for network, by in sums.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", required=True)
    parser.add_argument("--demos", type=int, required=True)
    parser.add_argument("--iterations", type=int, nargs="+", required=True, help="longer lengths, ascending")
    parser.add_argument("--learner", choices=table5.LEARNERS, default="pac-romannet")
    args = parser.parse_args()
    previous = table5.run_dir(args.learner, args.task, args.demos)  # the cell's own run, stopped at its budget
    reached = checkpoint_iteration(previous)  # where the copies resume from
    if reached == 0:
        raise SystemExit(f"no checkpoint of the cell's training run in {previous}")
    if args.iterations != sorted(args.iterations) or args.iterations[0] <= reached:
        raise SystemExit(f"--iterations must ascend from above the cell's {reached}")
    results = []
    for length in [reached, *args.iterations]:
        name = f"{args.task}-demos{args.demos}-it{length}"
        run, out = RUNS / args.learner / name, OUT / args.learner / name
        if not run.exists():
            shutil.copytree(previous, run)
        if length > reached:
            subprocess.run(["romannet", "train-demos", "--task", args.task, "--out", str(run), "--resume",
                            "--iterations", str(length)], check=True)
        subprocess.run(["romannet", "evaluate", "--task", args.task, "--policy", str(run), *TRAIN_SEEDS,
                        "--out", str(out), "--json", "--resume"], check=True, stdout=subprocess.DEVNULL)
        metrics = json.loads((out / "metrics.json").read_text())
        picks = [a for t in read_trials(out / "trials.jsonl") for a in t.actions if a.action.primitive == "pick"]
        log = read_log(run)
        losses = final_losses(log)
        results.append({"iterations": length, "mean_reward": metrics["mean_reward"],
                        "success_rate": metrics["success_rate"], "picks": len(picks),
                        "successful_picks": sum(a.success for a in picks), "final_training_loss": losses.pop("loss"),
                        "final_network_losses": losses})
        print(json.dumps(results[-1]), flush=True)
        previous = run
    write(f"table5-budget-{args.learner}-{args.task}-{args.demos}", {
        "learner": args.learner, "task": args.task, "demos": args.demos,
        "evaluation": "30 training seeds (2, 4, ..., 60)", "lengths": results,
        "per_demonstration_losses_at_longest": per_demonstration_losses(log)})


if __name__ == "__main__":
    main()
