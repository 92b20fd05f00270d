"""The paper's simulation results, reproduced at the CPU preset: Tables I-III and the Fig. 4 ablation.

    python -m benchmarks.experiments.paper_results list                # the experiments and which are done
    python -m benchmarks.experiments.paper_results run [NAME ...]      # train (resuming), evaluate, record; of a
                                                                       # recorded one, only the evaluations defined
                                                                       # since (default: the tables' runs, then the
                                                                       # diagnostics)
    python -m benchmarks.experiments.paper_results export [NAME ...]   # the package's pretrained models from their
                                                                       # runs

Every experiment is one training run (`romannet train ... --preset cpu --iterations 2500 --seed S`, in
runs/paper/NAME; an interrupted run resumes from its checkpoint the next time) followed by greedy evaluations
(`romannet evaluate --policy runs/paper/NAME --runs 30 --seed 0`, evaluation seeds 0-29, never seen in training).
Each writes benchmarks/results/paper-NAME.json: the commands, seed, iterations, training wall time (summed over
resumed parts), the machine, the metrics and the run's learning curve. The tables are generated from those files
only, by ``python -m benchmarks.reporting.results_tables tables`` (docs/results.md and docs/*.png), which reads the
experiments defined here. Settings were chosen on training logs, never on the evaluation seeds.
"""

from __future__ import annotations

import argparse
import datetime
import json
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from benchmarks.common import RESULTS, command, read_log, timed_training, write
from benchmarks.diagnostics.learning_curve import curves
from romannet.evaluation.pretrained import export_pretrained, pretrained_root
from romannet.learning.checkpoint import checkpoint_iteration

ITERATIONS = 2500  # the budget per training run (the paper trained for about 2,000)
RUNS = 30  # evaluation runs per case, as in the paper
SEEDS = (0, 1, 2)
RUN_ROOT = Path("runs/paper")
EVAL_ROOT = Path("out/paper")
#: The records of these experiments made with the CPU preset before the learning issue's options (the learning
#: curves of the tables compare against them; benchmarks/results/earlier/README.md says what they are).
EARLIER = RESULTS / "earlier"
CURVE_WINDOW = 250  # iterations per point of the learning curves
#: The shipped ``pretrained:NAME`` policies and the experiments behind them (the tables' seed-0 runs).
PRETRAINED = {"block-stacking": "stack5-s0", "clutter-removal": "clutter-s0"}


@dataclass(frozen=True)
class Experiment:
    """One training run and the evaluations of its greedy policy."""

    name: str
    train: tuple[str, ...]  # `romannet train` arguments besides --preset/--iterations/--seed/--out
    evaluations: dict[str, tuple[str, ...]] = field(default_factory=dict)  # label -> `romannet evaluate` arguments
    seed: int = 0

    @property
    def run_dir(self) -> Path:
        return RUN_ROOT / self.name

    @property
    def record(self) -> Path:
        return RESULTS / f"paper-{self.name}.json"


def _stacking(goal: int) -> tuple[str, ...]:
    return ("--task", "block-stacking", "--goal-height", str(goal))


ABLATION_GOAL = 4
#: The Fig. 4 methods: the reward and exploration of each (the full method's run is the Table III one at the goal).
ABLATIONS = {"baseline": ("--method", "baseline"), "tpg": ("--method", "tpg"), "pac-romannet": (),
             "no-prev-q": ("--no-prev-q",)}
#: The settings the CPU preset adopted beyond the paper for the learning issue, one ablation row each: the full
#: method with that setting turned back to the paper's, same seeds and budget, so that the table says what each
#: bought (the preset's comments point here).
#: (Overrides are checked in turn, so the xavier head's initial Q of 0 is set before the head itself.)
ADOPTED = {"xavier-head": ("model.initial_q=0", "model.head_init=xavier"), "zero-initial-q": ("model.initial_q=0",),
           "all-cells": ("learning.action_mask=all",), "no-progress-offset": ("learning.tpg.progress_offset=0",),
           "no-failure-memory": ("learning.failure_memory=false",), "full-pick-span": ("env.pick_span=full",)}
#: The adopted settings that act in evaluations only (``learning.*_in_training = false``), so their training runs
#: are the full method's: their ablation is the same runs evaluated once more with the setting turned back, on
#: clutter of 30 (Table I) and stacking to 4 (the ablation's case), an evaluation labelled ``CASE-NAME``.
ADOPTED_IN_EVALUATION = {"no-pick-clearance": ("learning.pick_clearance=false",),
                         "no-clearance-margin": ("learning.pick_clearance_margin_m=0",)}


def _set_flags(settings: tuple[str, ...]) -> tuple[str, ...]:
    """The command line's ``--set KEY=VALUE`` flags of ``settings``."""
    return tuple(flag for setting in settings for flag in ("--set", setting))


def _with_evaluation_ablations(label: str, arguments: tuple[str, ...]) -> dict[str, tuple[str, ...]]:
    """The evaluation ``label`` and, after it, the same with each of ADOPTED_IN_EVALUATION turned back."""
    return {label: arguments, **{f"{label}-{name}": (*arguments, *_set_flags(settings))
                                 for name, settings in ADOPTED_IN_EVALUATION.items()}}


def experiments() -> list[Experiment]:
    """All experiments: seed by seed the tables' runs (the pretrained models' first), then seed by seed the
    ablation's."""
    found = []
    for seed in SEEDS:
        found.append(Experiment(f"stack{ABLATION_GOAL}-s{seed}", _stacking(ABLATION_GOAL),
                                _with_evaluation_ablations(f"stack-{ABLATION_GOAL}", _stacking(ABLATION_GOAL)), seed))
        found.append(Experiment(
            f"clutter-s{seed}", ("--task", "clutter-removal", "--objects", "10"),
            {**_with_evaluation_ablations("clutter-30", ("--task", "clutter-removal", "--objects", "30")),
             "arrangements": ("--task", "challenging-arrangements")}, seed))
        for goal in (2, 3, 5):
            # the stack-of-5 policy is also tested on 4: it is the one pretrained:block-stacking ships
            tests = (goal, ABLATION_GOAL) if goal == 5 else (goal,)
            found.append(Experiment(f"stack{goal}-s{seed}", _stacking(goal),
                                    {f"stack-{test}": _stacking(test) for test in tests}, seed))
    rows = {**{method: flags for method, flags in ABLATIONS.items() if method != "pac-romannet"},
            **{name: _set_flags(settings) for name, settings in ADOPTED.items()}}
    for seed in SEEDS:
        for name, flags in rows.items():
            found.append(Experiment(f"ablation-{name}-s{seed}", (*_stacking(ABLATION_GOAL), *flags),
                                    {f"stack-{ABLATION_GOAL}": _stacking(ABLATION_GOAL)}, seed))
    return found


#: The diagnostic's rotation count: the CPU preset's 8 (45 degrees) against 16 (22.5 degrees; the paper has 18).
DIAGNOSTIC_ROTATIONS = 16


def diagnostics() -> list[Experiment]:
    """Experiments beside the tables, not rows of them: stacking to 4 with one setting changed, on the same seeds
    and budget as the Table III runs, to measure what that setting costs (here: the rotation step)."""
    return [Experiment(f"rotations{DIAGNOSTIC_ROTATIONS}-stack{ABLATION_GOAL}-s{seed}",
                       (*_stacking(ABLATION_GOAL), "--set", f"env.rotations={DIAGNOSTIC_ROTATIONS}"),
                       {f"stack-{ABLATION_GOAL}": _stacking(ABLATION_GOAL)}, seed)
            for seed in SEEDS]


def _train(experiment: Experiment) -> tuple[str, float]:
    """Train to ITERATIONS (resuming a stopped run); returns the command and the wall time summed over parts."""
    run_dir = experiment.run_dir
    command = ["romannet", "train", *experiment.train, "--preset", "cpu", "--iterations", str(ITERATIONS),
               "--seed", str(experiment.seed), "--out", str(run_dir)]
    try:
        spent = timed_training(command, run_dir, ITERATIONS)
    except subprocess.CalledProcessError as error:
        sys.exit(f"{experiment.name}: training stopped with exit code {error.returncode}")
    except RuntimeError as error:
        sys.exit(str(error))
    return " ".join(command), spent


def _evaluate(experiment: Experiment, label: str, arguments: tuple[str, ...]) -> dict:
    """One evaluation of the experiment's policy; an evaluation that was stopped (the arrangements' 330 trials
    outlast a session) resumes from its finished trials, and its wall time is that of the last part."""
    out = EVAL_ROOT / experiment.name / label
    command = ["romannet", "evaluate", *arguments, "--policy", str(experiment.run_dir), "--runs", str(RUNS),
               "--seed", "0", "--preset", "cpu", "--out", str(out), "--json"]
    resume = ["--resume"] if (out / "trials.jsonl").exists() else ["--overwrite"]
    started = time.monotonic()
    try:
        done = subprocess.run([*command, *resume], check=True, capture_output=True, text=True)
    except subprocess.CalledProcessError as error:
        sys.exit(f"{experiment.name}: evaluation {label} stopped: {(error.stderr or '').strip().splitlines()[-1:]}")
    return {"command": " ".join(command), "wall_time_s": round(time.monotonic() - started, 1),
            **json.loads(done.stdout)}


def ideal_actions(config: dict) -> int:
    """The fewest actions of a training trial: 2 (h - 1) for stacking, one pick per object for clutter."""
    task = config["task"]
    return 2 * (task["goal_height"] - 1) if task["name"] == "block-stacking" else task["objects"]


def learning_curve(run_dir: Path) -> list[dict]:
    """Per window of training iterations: the rates of ``benchmarks.diagnostics.learning_curve.curves``, the
    action success rate (the fraction of actions whose primitive succeeded) and the action efficiency of the trials
    completed in it."""
    rows = read_log(run_dir)
    ideal = ideal_actions(json.loads((run_dir / "config.json").read_text()))
    lengths: dict[int, int] = {}
    for row in rows:
        lengths[row["trial"]] = lengths.get(row["trial"], 0) + 1
    points = curves(rows, CURVE_WINDOW)
    for point in points:
        chunk = rows[point["start"] : point["end"]]
        completed = [row["trial"] for row in chunk if row["done"]]
        point["action_success_rate"] = sum(row["X"] for row in chunk) / len(chunk)
        point["action_efficiency"] = (sum(min(1.0, ideal / lengths[t]) for t in completed) / len(completed)
                                      if completed else None)
    return points


def run(experiment: Experiment) -> None:
    if experiment.record.exists():
        _complete(experiment)
        return
    print(f"{experiment.name}: training", flush=True)
    train_command, training_s = _train(experiment)
    evaluations = {}
    for label, arguments in experiment.evaluations.items():
        print(f"{experiment.name}: evaluating {label}", flush=True)
        evaluations[label] = _evaluate(experiment, label, arguments)
    write(f"paper-{experiment.name}", {
        "experiment": experiment.name, "seed": experiment.seed, "iterations": ITERATIONS,
        "train_command": train_command, "training_wall_time_s": round(training_s, 1),
        "evaluations": evaluations, "curve_window": CURVE_WINDOW, "curve": learning_curve(experiment.run_dir)})
    print(f"{experiment.name}: recorded {experiment.record}", flush=True)


def _missing_evaluations(experiment: Experiment, record: dict) -> list[str]:
    """The evaluations defined since ``experiment`` was recorded (an ablation added later), in definition order."""
    return [label for label in experiment.evaluations if label not in record["results"]["evaluations"]]


def _complete(experiment: Experiment) -> None:
    """A recorded experiment: the evaluations defined since it was recorded (an ablation added later), run on its
    run folder and added to its record, with the command and date of the addition; the rest stays as it was."""
    record = json.loads(experiment.record.read_text())
    missing = _missing_evaluations(experiment, record)
    if not missing:
        print(f"{experiment.name}: done ({experiment.record})")
        return
    if checkpoint_iteration(experiment.run_dir) < record["results"]["iterations"]:
        sys.exit(f"{experiment.name}: evaluations {', '.join(missing)} are not recorded, and its trained run is not "
                 f"in {experiment.run_dir} to add them (train it again: move its record aside)")
    for label in missing:
        print(f"{experiment.name}: evaluating {label} (added)", flush=True)
        record["results"]["evaluations"][label] = _evaluate(experiment, label, experiment.evaluations[label])
    record.setdefault("additions", []).append({"command": command(), "date": datetime.date.today().isoformat(),
                                               "evaluations": missing})
    experiment.record.write_text(json.dumps(record, indent=2) + "\n")
    print(f"{experiment.name}: added {', '.join(missing)} to {experiment.record}", flush=True)


def _state(experiment: Experiment) -> str:
    """Where ``experiment`` stands: recorded (with the evaluations a later definition added and its record still
    lacks), or the iteration its run folder's last checkpoint reached."""
    if not experiment.record.exists():
        return f"trained to {checkpoint_iteration(experiment.run_dir)}"
    missing = _missing_evaluations(experiment, json.loads(experiment.record.read_text()))
    return f"recorded, lacks {', '.join(missing)}" if missing else "recorded"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("list", help="the experiments and their state")
    run_parser = commands.add_parser("run", help="train, evaluate and record experiments (of recorded ones, the "
                                        "evaluations defined since)")
    run_parser.add_argument("names", nargs="*", help="experiments to run (default: all, in order)")
    export_parser = commands.add_parser("export", help="write the package's pretrained policies from their runs")
    export_parser.add_argument("names", nargs="*", help=f"policies among {', '.join(PRETRAINED)} (default: all)")
    args = parser.parse_args()
    known = {e.name: e for e in [*experiments(), *diagnostics()]}
    if args.command == "list":
        for e in known.values():
            print(f"{e.name:32s} {_state(e)}")
    elif args.command == "run":
        unknown = [n for n in args.names if n not in known]
        if unknown:
            sys.exit(f"unknown experiments {unknown}; see `python -m benchmarks.experiments.paper_results list`")
        for name in args.names or known:
            run(known[name])
    else:
        unknown = [n for n in args.names if n not in PRETRAINED]
        if unknown:
            sys.exit(f"unknown pretrained policies {unknown}; shipped from runs: {', '.join(PRETRAINED)}")
        for name in args.names or PRETRAINED:
            experiment = PRETRAINED[name]
            if not known[experiment].record.exists():
                sys.exit(f"pretrained:{name}: its experiment {experiment} is not recorded yet")
            print(f"pretrained:{name} <- {experiment}:", export_pretrained(known[experiment].run_dir,
                                                                      pretrained_root() / name,
                                                                      known[experiment].record))


if __name__ == "__main__":
    main()
