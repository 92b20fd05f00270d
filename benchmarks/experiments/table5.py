"""The paper's Table V: PAC-RoManNet learned from 1, 10, 100 (and 1000) demonstrations on the Ravens-10 tasks.

    python -m benchmarks.experiments.table5 list
    python -m benchmarks.experiments.table5 run [--tasks T ...] [--demos 1 10 100] [--iterations K]
                                                [--set KEY=VALUE ...] [--demo-workers W] [--eval-workers W]

For each task: the oracle's training demonstrations (`romannet demos --task T --episodes N --out demos/T-train`,
seeds 0, 2, 4, ...; grown as the cells need them, each cell uses the folder's first N episodes; with
``--demo-workers W`` > 1 the oracle's episodes run in W Ray workers, `--workers W`), then per cell
`romannet train-demos --task T --demos N --iterations K --seed 0 --out runs/table5/T-demosN` (resumed when
interrupted) and `romannet evaluate --task T --policy runs/table5/T-demosN --runs 100 --seed 1 --seed-step 2`
(the first 100 odd seeds, test variants: the Ravens test split; with ``--eval-workers W`` > 1 in W Ray workers,
the same trials as in one process; resumed when interrupted, so a cell withdrawn after a change to the code needs
its out/table5/T-demosN folder deleted too). Each cell writes
benchmarks/results/table5-T-N.json with its commands, model and imitation settings, wall times (training: summed
over resumed parts; evaluation: of its last part, with ``evaluation_resumed`` true when an earlier part's trials
were kept), machine and test reward; `python -m benchmarks.reporting.results_tables tables` puts them in
docs/results.md beside the paper's PAC-RoManNet and Transporter rows. Ravens-CPU preset throughout.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from benchmarks.common import RESULTS, timed_training, write
from romannet.files import whole_lines

TASKS = ("align-box-corner", "assembling-kits", "block-insertion", "manipulating-rope", "packing-boxes",
         "palletizing-boxes", "place-red-in-green", "stack-block-pyramid", "sweeping-piles", "towers-of-hanoi")
DEMOS = (1, 10, 100, 1000)
ITERATIONS = 500  # the table's stated budget
TEST_EPISODES = 100


def record_path(task: str, demos: int) -> Path:
    return RESULTS / f"table5-{task}-{demos}.json"


def kept_trials(trials: Path) -> int:
    """The trials `evaluate --resume` keeps from the file `trials`: its complete, non-blank lines (a last line
    cut off mid-write is dropped); 0 when there is no file."""
    if not trials.exists():
        return 0
    return sum(1 for line in whole_lines(trials.read_text(encoding="utf-8")).splitlines() if line.strip())


def _timed(command: list[str], capture: bool = False) -> tuple[float, str]:
    started = time.monotonic()
    done = subprocess.run(command, check=True, capture_output=capture, text=True)
    return time.monotonic() - started, done.stdout if capture else ""


def _workers(count: int) -> list[str]:
    return ["--workers", str(count)] if count > 1 else []


def run_cell(task: str, demos: int, iterations: int, settings: list[str], demo_workers: int = 1,
             eval_workers: int = 1) -> None:
    if record_path(task, demos).exists():
        print(f"{task} / {demos} demos: done")
        return
    data = Path("demos") / f"{task}-train"
    demos_command = ["romannet", "demos", "--task", task, "--episodes", str(demos), "--out", str(data),
                     *_workers(demo_workers)]
    demos_s, _ = _timed(demos_command)  # grows a folder that holds fewer episodes; returns at once otherwise
    run_dir = Path("runs/table5") / f"{task}-demos{demos}"
    train_command = ["romannet", "train-demos", "--task", task, "--demos", str(demos), "--data", str(data),
                     "--iterations", str(iterations), "--seed", "0", "--out", str(run_dir),
                     *(part for setting in settings for part in ("--set", setting))]
    train_s = timed_training(train_command, run_dir, iterations)
    out = Path("out/table5") / f"{task}-demos{demos}"
    evaluate_command = ["romannet", "evaluate", "--task", task, "--policy", str(run_dir), "--runs",
                        str(TEST_EPISODES), "--seed", "1", "--seed-step", "2", "--split", "test",
                        "--out", str(out), "--json", "--resume", *_workers(eval_workers)]
    resumed = kept_trials(out / "trials.jsonl") > 0
    evaluate_s, printed = _timed(evaluate_command, capture=True)
    metrics = json.loads(printed)
    run_config = json.loads((run_dir / "config.json").read_text())
    write(f"table5-{task}-{demos}", {
        "task": task, "demos": demos, "iterations": iterations, "demos_command": " ".join(demos_command),
        "train_command": " ".join(train_command), "evaluate_command": " ".join(evaluate_command),
        "demos_wall_time_s": round(demos_s, 1), "training_wall_time_s": round(train_s, 1),
        "evaluation_wall_time_s": round(evaluate_s, 1), "evaluation_resumed": resumed, "test_episodes": TEST_EPISODES,
        **{section: run_config[section] for section in ("model", "imitation")},
        "mean_reward": metrics["mean_reward"], "success_rate": metrics["success_rate"]})
    print(f"{task} / {demos} demos: mean test reward {metrics['mean_reward']:.3f}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("list", help="the cells and which are recorded")
    run = commands.add_parser("run", help="record, train and evaluate the cells not yet recorded")
    run.add_argument("--tasks", nargs="*", choices=TASKS, default=list(TASKS))
    run.add_argument("--demos", nargs="*", type=int, choices=DEMOS, default=[1, 10, 100])
    run.add_argument("--iterations", type=int, default=ITERATIONS)
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="a configuration override for every cell's training, e.g. model.precision=bfloat16")
    run.add_argument("--demo-workers", type=int, default=1,
                     help="Ray workers that generate the demonstrations (default 1: no Ray)")
    run.add_argument("--eval-workers", type=int, default=1,
                     help="Ray workers that run the test episodes (default 1: no Ray)")
    args = parser.parse_args()
    if args.command == "list":
        for task in TASKS:
            print(task, " ".join(f"{n}:{'done' if record_path(task, n).exists() else '-'}" for n in DEMOS))
        return
    if args.iterations < 1:
        sys.exit("--iterations must be >= 1")
    for option, count in (("--demo-workers", args.demo_workers), ("--eval-workers", args.eval_workers)):
        if count < 1:
            sys.exit(f"{option} must be >= 1, got {count}")
    failed = []
    for demos in sorted(args.demos):  # every task at few demonstrations first, as the issue asks
        for task in args.tasks:
            try:
                run_cell(task, demos, args.iterations, args.set, args.demo_workers, args.eval_workers)
            except subprocess.CalledProcessError as error:  # the other cells go on; the failure is reported
                print(f"{task} / {demos} demos: failed: {' '.join(error.cmd)} exited with {error.returncode}",
                      flush=True)
                failed.append(f"{task}/{demos}")
    if failed:
        sys.exit(f"cells that failed: {', '.join(failed)}")


if __name__ == "__main__":
    main()
