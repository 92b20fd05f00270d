"""The paper's Table V: PAC-RoManNet and the Transporter Networks baseline learned from 1, 10, 100 (and 1000)
demonstrations on the Ravens-10 tasks, each cell with its learning curve.

    python -m benchmarks.experiments.table5 list
    python -m benchmarks.experiments.table5 run [--learner ROW] [--tasks T ...] [--demos 1 10]
                                                [--iterations K] [--minutes M] [--curve-episodes E]
                                                [--set KEY=VALUE ...] [--demo-workers W] [--eval-workers W]

For each task: the oracle's training demonstrations (`romannet demos --task T --episodes N --out demos/T-train`,
seeds 0, 2, 4, ...; grown as the cells need them, each cell uses the folder's first N episodes; with
``--demo-workers W`` > 1 the oracle's episodes run in W Ray workers, `--workers W`). A row of the table
(``--learner``, ``LEARNERS``) is a learner and the settings that make it: "pac-romannet" and "transporter" as
their learners default, and "pac-romannet-pick-crop", PAC-RoManNet with its pick-centred PlaceNet
(``imitation.place_condition=pick-crop``; ours, not the paper's) after a pick at yaw 0
(``imitation.rotate_pick=false``, as the Transporter's attention: the place's rotation is learned relative to the
pick's, so the pick's yaw adds nothing; docs/findings.md gives the probe that chose it); on sweeping-piles, a push
task, neither setting applies, and its cell is the "pac-romannet" row's (``Row.push_row``). Then per cell, row L,
task T, N demonstrations:
`romannet train-demos --task T --learner L' --demos N --iterations K --minutes M --seed 0 [--set the row's
settings] --set imitation.keep_at=[...] --out runs/table5/L/T-demosN` (L' the row's learner; resumed when
interrupted), which trains for K
iterations (default 10,000) or M minutes (default 60, the training time summed over resumed parts), whichever
comes first, and keeps the checkpoints of the learning curve's points, 1,000, 2,000, 5,000 and 10,000 iterations
up to K, and K. Every curve checkpoint the run kept is then evaluated on the test seeds, `romannet evaluate --task
T --policy runs/table5/L/T-demosN --checkpoint I --runs E --seed 1 --seed-step 2 --split test --out
out/table5/L/T-demosN-itI --json --resume` (Ravens' test split: odd seeds, test variants): the last one, where the
run stopped, on the first 100 odd seeds, the earlier ones on the first ``--curve-episodes`` (default 20), to bound
the cost. The table reports the last checkpoint: none is chosen by its test reward, or by anything else. With
``--eval-workers W`` > 1 the episodes run in W Ray workers (the same trials as in one process; either
workers option without Ray installed is refused before the first cell). Evaluations
resume when interrupted, so a cell withdrawn after a change to the code needs its out/table5/L/T-demosN-it*
folders deleted too.

Each cell writes benchmarks/results/table5-L-T-N.json with its commands, its budget (the iterations asked for
and reached, the minutes' cap, the training minutes spent and whether the cap stopped it), the learner's network
and the imitation settings it reads, wall times (training: summed over resumed parts; evaluation: of the last
part of each checkpoint's, with ``evaluation_resumed`` true when an earlier part's trials were kept), machine, the last
checkpoint's test reward and the curve, [{iteration, episodes, mean_reward}]; `python -m
benchmarks.reporting.results_tables tables` puts them in docs/results.md beside the paper's PAC-RoManNet and
Transporter rows, and the curves in docs/table5-curves.png. Ravens-CPU preset throughout. The 500-iteration
PAC-RoManNet cells made before the curves are in benchmarks/results/earlier/ (see its README).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmarks.common import RESULTS, timed_training, write
from romannet.distributed import require_ray
from romannet.errors import RomannetError
from romannet.files import whole_lines
from romannet.learning.checkpoint import checkpoint_iteration
from romannet.learning.config import PAC_ROMANNET_ONLY_IMITATION
from romannet.learning.imitation import task_kind
from romannet.learning.runs import run_time
from romannet.tasks import TASKS as TASK_CLASSES

TASKS = ("align-box-corner", "assembling-kits", "block-insertion", "manipulating-rope", "packing-boxes",
         "palletizing-boxes", "place-red-in-green", "stack-block-pyramid", "sweeping-piles", "towers-of-hanoi")
DEMOS = (1, 10, 100, 1000)
@dataclass(frozen=True)
class Row:
    """A row of the table: the learner that trains its cells (``train-demos --learner``), the configuration
    section of its networks, the --set assignments that make it, and the row whose cells a push task's are
    (``push_row``: where the settings change only the pick-and-place networks, a push task trains the same run)."""

    learner: str
    networks: str
    settings: tuple[str, ...] = ()
    push_row: str | None = None


#: The table's rows (``table5 run --learner``), by the name their records and folders carry.
LEARNERS = {"pac-romannet": Row("pac-romannet", "model"), "transporter": Row("transporter", "transporter"),
            "pac-romannet-pick-crop": Row("pac-romannet", "model",
                                          ("imitation.place_condition=pick-crop", "imitation.rotate_pick=false"),
                                          push_row="pac-romannet")}
#: The learning curve's points (training iterations), as far as a cell's budget goes.
CURVE = (1000, 2000, 5000, 10000)
ITERATIONS = 10000  # a cell's budget: iterations, and minutes of training, whichever runs out first
MINUTES = 60.0
TEST_EPISODES = 100  # the last checkpoint's, the table's figure
CURVE_EPISODES = 20  # each earlier checkpoint's
RUNS, OUT = Path("runs/table5"), Path("out/table5")


@dataclass(frozen=True)
class Budget:
    """A cell's training budget (``iterations``, or ``minutes`` of training, whichever runs out first) and the test
    episodes of each earlier checkpoint of its curve."""

    iterations: int
    minutes: float
    curve_episodes: int


def cell_row(learner: str, task: str) -> str:
    """The row whose cell row ``learner``'s on ``task`` is: its ``push_row`` on a push task, where it has one,
    else itself."""
    push_row = LEARNERS[learner].push_row
    return push_row if push_row is not None and task_kind(TASK_CLASSES[task].primitives) == "push" else learner


def record_path(learner: str, task: str, demos: int) -> Path:
    """A cell's record in benchmarks/results/."""
    return RESULTS / f"table5-{learner}-{task}-{demos}.json"


def run_dir(learner: str, task: str, demos: int) -> Path:
    """A cell's training run."""
    return RUNS / learner / f"{task}-demos{demos}"


def evaluation_dir(learner: str, task: str, demos: int, iteration: int) -> Path:
    """The evaluation of a cell's checkpoint of ``iteration``."""
    return OUT / learner / f"{task}-demos{demos}-it{iteration}"


def last_evaluation_dir(learner: str, task: str, demos: int) -> Path:
    """The evaluation of a cell's last evaluated checkpoint (the table's figure); exits naming the folder when the
    cell has none."""
    prefix = f"{task}-demos{demos}-it"
    iterations = {folder.name.removeprefix(prefix): folder for folder in (OUT / learner).glob(f"{prefix}*")}
    found = {int(iteration): folder for iteration, folder in iterations.items() if iteration.isdigit()}
    if not found:
        raise SystemExit(f"no evaluation of the cell {learner} {task} {demos} in {OUT / learner}")
    return found[max(found)]


def curve_checkpoints(iterations: int) -> list[int]:
    """The iterations whose checkpoints a run of ``iterations`` keeps (``imitation.keep_at``): the curve's points
    up to ``iterations``, and ``iterations``."""
    return sorted({point for point in CURVE if point <= iterations} | {iterations})


def evaluated_checkpoints(kept: list[int], reached: int) -> list[int]:
    """The checkpoints of a run that stopped at iteration ``reached`` that its curve evaluates: those of ``kept``
    before it, then the one it stopped at (a time limit may stop it between two points)."""
    return [point for point in kept if point < reached] + [reached]


def kept_trials(trials: Path) -> int:
    """The trials `evaluate --resume` keeps from the file `trials`: its complete, non-blank lines (a last line
    cut off mid-write is dropped); 0 when there is no file."""
    if not trials.exists():
        return 0
    return sum(1 for line in whole_lines(trials.read_text(encoding="utf-8")).splitlines() if line.strip())


def _timed(command: list[str], capture: bool = False) -> tuple[float, str]:
    """Run ``command``: its wall seconds, and its stdout when ``capture``."""
    started = time.monotonic()
    done = subprocess.run(command, check=True, capture_output=capture, text=True)
    return time.monotonic() - started, done.stdout if capture else ""


def _workers(count: int) -> list[str]:
    return ["--workers", str(count)] if count > 1 else []


def evaluate_checkpoint(task: str, run: Path, iteration: int, episodes: int, out: Path,
                        workers: int) -> dict[str, Any]:
    """Evaluate the run's checkpoint of ``iteration`` on the first ``episodes`` odd seeds of the test split into
    ``out`` (resumed): {"command", "metrics" (evaluate's --json), "wall_s" (of this part), "resumed" (whether an
    earlier part's trials were kept)}."""
    command = ["romannet", "evaluate", "--task", task, "--policy", str(run), "--checkpoint", str(iteration),
               "--runs", str(episodes), "--seed", "1", "--seed-step", "2", "--split", "test", "--out", str(out),
               "--json", "--resume", *_workers(workers)]
    resumed = kept_trials(out / "trials.jsonl") > 0
    wall_s, printed = _timed(command, capture=True)
    return {"command": command, "metrics": json.loads(printed), "wall_s": wall_s, "resumed": resumed}


def applied_imitation(run_config: dict[str, Any], learner: str) -> dict[str, Any]:
    """The run's saved imitation settings that row ``learner``'s learner reads (the Transporter's ignores
    ``PAC_ROMANNET_ONLY_IMITATION``), so that a record does not list settings that had no effect."""
    ignored = PAC_ROMANNET_ONLY_IMITATION if LEARNERS[learner].learner == "transporter" else ()
    return {key: value for key, value in run_config["imitation"].items() if key not in ignored}


def run_cell(learner: str, task: str, demos: int, budget: Budget, settings: list[str], demo_workers: int = 1,
             eval_workers: int = 1) -> None:
    """Train, evaluate and record one cell of row ``learner`` (``settings``: --set assignments for its training,
    after the row's own), unless recorded; a push task's cell of a row with a ``push_row`` is that row's."""
    if (owner := cell_row(learner, task)) != learner:
        print(f"{learner} / {task}: a push task, whose cell is {owner}'s (the same run)", flush=True)
        learner = owner
    record = record_path(learner, task, demos)
    if record.exists():
        print(f"{learner} / {task} / {demos} demos: done")
        return
    data = Path("demos") / f"{task}-train"
    demos_command = ["romannet", "demos", "--task", task, "--episodes", str(demos), "--out", str(data),
                     *_workers(demo_workers)]
    demos_s, _ = _timed(demos_command)  # grows a folder that holds fewer episodes; returns at once otherwise
    run = run_dir(learner, task, demos)
    kept = curve_checkpoints(budget.iterations)
    row = LEARNERS[learner]
    train_command = ["romannet", "train-demos", "--task", task, "--learner", row.learner, "--demos", str(demos),
                     "--data", str(data), "--iterations", str(budget.iterations), "--minutes", f"{budget.minutes:g}",
                     "--seed", "0", "--out", str(run),
                     *(part for setting in (*row.settings, *settings) for part in ("--set", setting)),
                     "--set", f"imitation.keep_at=[{','.join(map(str, kept))}]"]  # after --set: the curve's own
    train_s = timed_training(train_command, run, budget.iterations)
    reached = checkpoint_iteration(run)
    training_s, timed_out = run_time(run)
    evaluations = [evaluate_checkpoint(task, run, point, TEST_EPISODES if point == reached else budget.curve_episodes,
                                       evaluation_dir(learner, task, demos, point), eval_workers)
                   for point in evaluated_checkpoints(kept, reached)]
    last = evaluations[-1]["metrics"]
    run_config = json.loads((run / "config.json").read_text())
    write(record.stem, {
        "learner": learner, "task": task, "demos": demos,
        "budget": {"iterations": budget.iterations, "minutes": budget.minutes, "iterations_reached": reached,
                   "training_minutes": round(training_s / 60, 1), "stopped_by_time": timed_out},
        "demos_command": " ".join(demos_command), "train_command": " ".join(train_command),
        "evaluate_commands": [" ".join(e["command"]) for e in evaluations],
        "run_dir": str(run), "evaluation_dir": str(evaluation_dir(learner, task, demos, reached)),
        "demos_wall_time_s": round(demos_s, 1), "training_wall_time_s": round(train_s, 1),
        "evaluation_wall_time_s": round(sum(e["wall_s"] for e in evaluations), 1),
        "evaluation_resumed": any(e["resumed"] for e in evaluations),
        "test_episodes": TEST_EPISODES, "curve_episodes": budget.curve_episodes,
        row.networks: run_config[row.networks], "imitation": applied_imitation(run_config, learner),
        "mean_reward": last["mean_reward"], "success_rate": last["success_rate"],
        "curve": [{"iteration": e["metrics"]["checkpoint"], "episodes": e["metrics"]["runs"],
                   "mean_reward": e["metrics"]["mean_reward"]} for e in evaluations]}, record.parent)
    stop = f"stopped by the {budget.minutes:g}-minute cap" if timed_out else "its iterations done"
    print(f"{learner} / {task} / {demos} demos: {reached} iterations ({stop}), mean test reward "
          f"{last['mean_reward']:.3f}", flush=True)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("list", help="the cells and which are recorded")
    run = commands.add_parser("run", help="record, train and evaluate the cells not yet recorded")
    run.add_argument("--learner", choices=list(LEARNERS), default="pac-romannet",
                     help="the table's row: a learner (train-demos --learner) and its settings (default "
                     "pac-romannet)")
    run.add_argument("--tasks", nargs="*", choices=TASKS, default=list(TASKS))
    run.add_argument("--demos", nargs="*", type=int, choices=DEMOS, default=[1, 10])
    run.add_argument("--iterations", type=int, default=ITERATIONS,
                     help=f"a cell's training iterations, at most (default {ITERATIONS})")
    run.add_argument("--minutes", type=float, default=MINUTES,
                     help=f"a cell's minutes of training, at most (default {MINUTES:g})")
    run.add_argument("--curve-episodes", type=int, default=CURVE_EPISODES,
                     help=f"test episodes of each curve checkpoint before the last (default {CURVE_EPISODES}; the "
                     f"last has {TEST_EPISODES})")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="a configuration override for every cell's training, e.g. model.precision=bfloat16")
    run.add_argument("--demo-workers", type=int, default=1,
                     help="Ray workers that generate the demonstrations (default 1: no Ray)")
    run.add_argument("--eval-workers", type=int, default=1,
                     help="Ray workers that run the test episodes (default 1: no Ray)")
    return parser


def main() -> None:
    args = _parser().parse_args()
    if args.command == "list":
        for learner in LEARNERS:
            for task in TASKS:
                print(learner, task, " ".join(f"{n}:{'done' if record_path(learner, task, n).exists() else '-'}"
                                              for n in DEMOS))
        return
    if not args.minutes > 0:
        sys.exit(f"--minutes must be > 0, got {args.minutes:g}")
    workers = (("--demo-workers", args.demo_workers), ("--eval-workers", args.eval_workers))
    for option, count in (("--iterations", args.iterations), ("--curve-episodes", args.curve_episodes), *workers):
        if count < 1:
            sys.exit(f"{option} must be >= 1, got {count}")
    for option, count in workers:
        if count > 1:
            try:  # now, not after a cell's hour of training
                require_ray(count, option)
            except RomannetError as error:
                sys.exit(str(error))
    budget = Budget(args.iterations, args.minutes, args.curve_episodes)
    failed = []
    for demos in sorted(args.demos):  # every task at few demonstrations first, as the issue asks
        for task in args.tasks:
            try:
                run_cell(args.learner, task, demos, budget, args.set, args.demo_workers, args.eval_workers)
            except subprocess.CalledProcessError as error:  # the other cells go on; the failure is reported
                print(f"{args.learner} / {task} / {demos} demos: failed: {' '.join(error.cmd)} exited with "
                      f"{error.returncode}", flush=True)
                failed.append(f"{args.learner}/{task}/{demos}")
    if failed:
        sys.exit(f"cells that failed: {', '.join(failed)}")


if __name__ == "__main__":
    main()
