"""Probes for the learning issue: one training run with some settings changed, judged on training seeds only.

    python -m benchmarks.experiments.probes run NAME --task clutter-removal --objects 10 \
        --set model.head_init=zero --set learning.action_mask=objects [--iterations 2500] [--seed 0]
    python -m benchmarks.experiments.probes run today --task clutter-removal --objects 10 \
        --policy pretrained:clutter-removal
    python -m benchmarks.experiments.probes run mask-zero-offset1-memory --task clutter-removal --objects 10 \
        --policy runs/probes/mask-zero-offset1 --set learning.failure_memory=true
    python -m benchmarks.experiments.probes list

A probe trains ``romannet train --preset cpu`` into runs/probes/NAME (resuming a stopped run), then evaluates the
greedy policy on scenes of the training seeds' range (``--seed 1500000000``, never the evaluation seeds 0, 1, ...
that the tables use): the task it trained on and, for clutter, clutter of 30. It writes
benchmarks/results/probe-NAME.json: the commands, what was changed, the training log's learning curve, the last
500 iterations' success rates and completed trials, and the metrics of each evaluation (with each trial's pick
success and the standard error of their mean, which ``list`` prints as +-). Settings are chosen on these records;
the tables' runs (``benchmarks.experiments.paper_results``) are the final measurement. Ten trials (the default
``--runs``) tell apart only large differences; ``--runs 30`` is the paper's count of trials a case.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
from pathlib import Path

from benchmarks.common import RESULTS, read_log, timed_training, write
from benchmarks.diagnostics.learning_curve import curves
from romannet.evaluation.metrics import trial_pick_success
from romannet.evaluation.records import TRIALS_NAME, TrialRecord, read_trials

RUN_ROOT = Path("runs/probes")
EVAL_ROOT = Path("out/probes")
#: Evaluation scenes of a probe: from this seed on, inside the training seeds' range (>= 1e9) and apart from the
#: scenes the training runs themselves draw (1e9 + seed * 1_000_003 + trial, below 1.01e9 for seeds under 10).
PROBE_SEED = 1_500_000_000
CURVE_WINDOW = 250
LAST = 500  # iterations of the training log's closing figures


def task_flags(task: str, objects: int | None, goal_height: int | None) -> list[str]:
    flags = ["--task", task]
    flags += ["--objects", str(objects)] if objects is not None else []
    flags += ["--goal-height", str(goal_height)] if goal_height is not None else []
    return flags


def closing_figures(rows: list[dict]) -> dict:
    """The last LAST iterations of a training log: each primitive's success rate, trials ended and completed."""
    last = rows[-LAST:]
    figures = {"iterations": len(last), "trials_ended": sum(r["trial_end"] for r in last),
               "trials_completed": sum(r["done"] for r in last)}
    for primitive in ("push", "pick", "place"):
        tries = [r["X"] for r in last if r["primitive"] == primitive]
        figures[f"{primitive}_success_rate"] = sum(tries) / len(tries) if tries else None
    return figures


def evaluate(name: str, policy: str, label: str, flags: list[str], runs: int, sets: list[str]) -> dict:
    """``sets``: the probe's ``--set`` arguments, given to the evaluation too (a probe of a policy alone changes
    how it is evaluated)."""
    out = EVAL_ROOT / name / label
    command = ["romannet", "evaluate", *flags, "--policy", policy, "--runs", str(runs), "--seed",
               str(PROBE_SEED), "--out", str(out), "--json", *sets]
    resume = ["--resume"] if (out / "trials.jsonl").exists() else []
    result = subprocess.run([*command, *resume], check=True, capture_output=True, text=True)
    metrics = json.loads(result.stdout)
    return {"command": " ".join(command), **{key: metrics[key] for key in (
        "completion_rate", "pick_success_rate", "action_efficiency") if key in metrics},
        **pick_success_spread(read_trials(out / TRIALS_NAME))}


def pick_success_spread(records: list[TrialRecord]) -> dict:
    """Each trial's pick success and their mean's standard error: ten trials of one scene family spread widely
    (clutter of 30 moved by 7 points between its first 10 trials and all 30, docs/findings.md), and a probe's
    difference within a few standard errors tells its settings apart from nothing."""
    rates = [rate for rate in map(trial_pick_success, records) if rate is not None]
    error = statistics.stdev(rates) / math.sqrt(len(rates)) if len(rates) > 1 else None
    return {"trial_pick_success": [round(rate, 4) for rate in rates], "pick_success_standard_error": error}


def figures(metrics: dict) -> str:
    """An evaluation's completion / pick success (+- its standard error where recorded) / action efficiency, %."""
    error = metrics.get("pick_success_standard_error")
    spread = f" +- {100 * error:.1f}" if error is not None else ""
    return (f"{100 * metrics['completion_rate']:.1f} / {100 * metrics['pick_success_rate']:.1f}{spread} / "
            f"{100 * metrics['action_efficiency']:.1f}")


def run(args: argparse.Namespace) -> None:
    flags = task_flags(args.task, args.objects, args.goal_height)
    record = {"name": args.name, "changed": args.set}
    sets = [item for assignment in args.set for item in ("--set", assignment)]
    if args.policy is None:  # a probe of its own training run
        run_dir = RUN_ROOT / args.name
        command = ["romannet", "train", *flags, "--preset", "cpu", "--iterations", str(args.iterations), "--seed",
                   str(args.seed), "--out", str(run_dir), *sets]
        training_s = timed_training(command, run_dir, args.iterations)
        rows = read_log(run_dir)
        record |= {"train_command": " ".join(command), "training_wall_time_s": round(training_s, 1),
                   "closing": closing_figures(rows), "curve_window": CURVE_WINDOW,
                   "curve": curves(rows, CURVE_WINDOW)}
    policy = args.policy or str(RUN_ROOT / args.name)
    evaluations = {"trained": evaluate(args.name, policy, "trained", flags, args.runs, sets)}
    if args.task == "clutter-removal":
        evaluations["clutter-30"] = evaluate(args.name, policy, "clutter-30", task_flags(args.task, 30, None),
                                             args.runs, sets)
    path = write(f"probe-{args.name}", {**record, "evaluations": evaluations,
                                        "evaluation_seeds": f"{PROBE_SEED} to {PROBE_SEED + args.runs - 1}"})
    print(f"{args.name}: {json.dumps(evaluations)}; written to {path}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("list", help="the recorded probes and their figures")
    probe = commands.add_parser("run", help="train (resuming) and evaluate one probe, and record it")
    probe.add_argument("name")
    probe.add_argument("--task", required=True)
    probe.add_argument("--objects", type=int)
    probe.add_argument("--goal-height", type=int)
    probe.add_argument("--iterations", type=int, default=2500)
    probe.add_argument("--seed", type=int, default=0)
    probe.add_argument("--runs", type=int, default=10, help="evaluation trials of each case (default 10)")
    probe.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    probe.add_argument("--policy", help="evaluate this policy (e.g. pretrained:clutter-removal) instead of training; "
                       "the --set arguments then change its evaluation only")
    args = parser.parse_args()
    if args.command == "list":
        for path in sorted(RESULTS.glob("probe-*.json")):
            record = json.loads(path.read_text())
            if not record["command"].startswith(f"python -m {__spec__.name} "):
                continue  # another module's probe (the demonstrations', probe-demos-*)
            results = record["results"]
            print(f"{results['name']:30s} {' '.join(results['changed']) or '(preset)':60s} "
                  f"{'  '.join(f'{label}: {figures(metrics)}' for label, metrics in results['evaluations'].items())}")
        return
    try:
        run(args)
    except subprocess.CalledProcessError as error:
        sys.exit(f"{args.name}: {' '.join(error.cmd[:2])} stopped with exit code {error.returncode}: "
                 f"{(error.stderr or '').strip().splitlines()[-1:] }")


if __name__ == "__main__":
    main()
