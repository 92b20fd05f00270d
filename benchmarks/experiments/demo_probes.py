"""Probes for the demonstration learners: one ``train-demos`` run with some settings changed, judged on training
seeds only.

    python -m benchmarks.experiments.demo_probes run NAME --task T --demos N --iterations K [--set KEY=VALUE ...]

Records the task's training demonstrations where the folder holds fewer (`romannet demos --task T --episodes N+20
--out demos/T-train`, as ``benchmarks.experiments.table5``; the 20 beyond the first N are held out), trains
`romannet train-demos --task T --demos N --iterations K --seed 0 --out runs/demo-probes/NAME` (resuming a stopped
run), then evaluates the policy on 30 training seeds (2, 4, ..., 60, the train split; never the odd test seeds that
Table V reports) into out/demo-probes/NAME. Writes benchmarks/results/probe-demos-NAME.json: the commands, the
settings changed, the training's wall seconds (summed over resumed parts) and seconds per iteration, the closing
training losses, the final weights' cross-entropy over every rotation on the N learned and the 20 held-out
demonstrations (``benchmarks.diagnostics.heldout_loss``: it compares runs of different sampled softmaxes, with less
noise than 30 episodes' success), its split into the position's and the rotation's terms and the decisions' distances
to the labels, the mean reward, the success rate and the picks that held an object. Settings of the demonstration
learners are chosen on these records; Table V's cells are the final measurement.
"""

from __future__ import annotations

import argparse
import json
import subprocess
from pathlib import Path

from benchmarks.common import read_log, timed_training, write
from benchmarks.diagnostics import heldout_loss
from benchmarks.diagnostics.table5_actions import final_losses
from benchmarks.experiments.table5_budget import TRAIN_SEEDS
from romannet.evaluation.records import read_trials

RUN_ROOT, EVAL_ROOT = Path("runs/demo-probes"), Path("out/demo-probes")
#: Demonstrations recorded beyond the N a probe learns from, whose loss it reports.
HELDOUT_DEMOS = 20


def probe(name: str, task: str, demos: int, iterations: int, sets: list[str]) -> dict:
    """Train and evaluate one probe; returns its record's results."""
    data = Path("demos") / f"{task}-train"
    subprocess.run(["romannet", "demos", "--task", task, "--episodes", str(demos + HELDOUT_DEMOS), "--out",
                    str(data)], check=True, stdout=subprocess.DEVNULL)
    run = RUN_ROOT / name
    overrides = [part for setting in sets for part in ("--set", setting)]
    train = ["romannet", "train-demos", "--task", task, "--demos", str(demos), "--data", str(data),
             "--iterations", str(iterations), "--seed", "0", "--out", str(run), *overrides]
    seconds = timed_training(train, run, iterations)
    losses = heldout_loss.score(run, HELDOUT_DEMOS, [None])["checkpoints"][0]
    out = EVAL_ROOT / name
    evaluate = ["romannet", "evaluate", "--task", task, "--policy", str(run), *TRAIN_SEEDS, "--out", str(out),
                "--json", "--resume"]
    metrics = json.loads(subprocess.run(evaluate, check=True, capture_output=True, text=True).stdout)
    picks = [a for t in read_trials(out / "trials.jsonl") for a in t.actions if a.action.primitive == "pick"]
    return {"task": task, "demos": demos, "iterations": iterations, "set": sets, "train_command": " ".join(train),
            "evaluate_command": " ".join(evaluate), "evaluation": "30 training seeds (2, 4, ..., 60)",
            "training_wall_time_s": round(seconds, 1), "seconds_per_iteration": round(seconds / iterations, 3),
            "final_losses": final_losses(read_log(run)),
            "full_losses": {"trained": losses["trained"], "heldout": losses["heldout"]},
            "full_losses_split": losses["split"], "decisions": losses["decisions"],
            "mean_reward": metrics["mean_reward"], "success_rate": metrics["success_rate"], "picks": len(picks),
            "successful_picks": sum(a.success for a in picks)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run", help="train and evaluate one probe")
    run.add_argument("name")
    run.add_argument("--task", required=True)
    run.add_argument("--demos", type=int, required=True)
    run.add_argument("--iterations", type=int, required=True)
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a training override")
    args = parser.parse_args()
    results = probe(args.name, args.task, args.demos, args.iterations, args.set)
    write(f"probe-demos-{args.name}", results)
    print(json.dumps({key: results[key] for key in ("mean_reward", "seconds_per_iteration", "final_losses")}))


if __name__ == "__main__":
    main()
