"""Scaling out with Ray at the CPU preset: evaluation trials per minute with 1 and 2 workers, and acting steps per
second with 1 and 2 actors (the networks on the CPU, whatever the machine has).

    python -m benchmarks.timings.scaling [--trials 10] [--iterations 100] [--warmup 10] [--record scaling]

* Evaluation: the oracle on block stacking to height 2, ``--trials`` trials (seeds 0, 1, ...), as ``romannet
  evaluate`` runs them with 1 worker (one process, no Ray) and with ``--workers 2``. Timed from the call to the
  last record, the simulators' set-up included (in the workers too; the local Ray cluster is started before), and
  in steady state: the trials after each worker's first over the time after those. The two runs' metrics must be
  identical (each trial is seeded by its index).
* Acting: ``romannet train --actors N`` (N = 1, 2; the learner is a process of its own) on block stacking to 2,
  untrained networks. Steps per second are the transitions the learner took in per second after the first
  ``--warmup`` (the actors' start-up left out), over ``--iterations`` more; beside them the one-process trainer's
  iterations per second (acting and learning in turn), timed the same way.

Timings beside other jobs say little: run it on an otherwise idle machine. Writes benchmarks/results/<record>.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from collections import Counter
from functools import partial
from pathlib import Path
from typing import Any

from benchmarks.common import write
from romannet.config import load_config
from romannet.distributed import ray_session
from romannet.evaluation.factory import make_env, make_policy
from romannet.evaluation.harness import evaluate, trial_plan
from romannet.evaluation.metrics import summarise
from romannet.evaluation.parallel import evaluate_parallel
from romannet.learning.actors import ActorLearner
from romannet.learning.trainer import Trainer

TASK = ["task.name='block-stacking'", "task.goal_height=2"]


def time_evaluation(config: Any, trials: int, workers: int) -> dict[str, Any]:
    """Trials per minute of the oracle with ``workers`` workers (1: one process), and the metrics."""
    plan = trial_plan([None], trials, 0)
    ended: list[float] = []

    def mark(_: Any) -> None:
        ended.append(time.perf_counter())

    started = time.perf_counter()
    if workers == 1:
        env = make_env(config.task, config.sim, config.env)
        records = evaluate(env, make_policy("oracle", env), "oracle", plan, on_trial=mark)
        env.close()
    else:
        records = evaluate_parallel(config, "oracle", plan, workers, on_trial=mark, device="cpu")
    wall = ended[-1] - started
    steady = (ended[-1] - ended[workers - 1]) / 60  # after each worker's first trial, which includes its set-up
    metrics = summarise(records, config.task.name, "oracle")
    return {"workers": workers, "trials": trials, "wall_s": round(wall, 2),
            "trials_per_minute_with_setup": round(trials / wall * 60, 2),
            "trials_per_minute": round((trials - workers) / steady, 2),
            "metrics": {k: metrics[k] for k in ("completion_rate", "pick_success_rate", "action_efficiency")}}


def time_acting(config: Any, actors: int, iterations: int, warmup: int) -> dict[str, Any]:
    """Transitions per second taken in by the learner of ``actors`` actors (0: the one-process trainer)."""
    stamps: list[float] = []
    by_actor: Counter[int] = Counter()

    def on_iteration(row: dict[str, Any]) -> None:
        stamps.append(time.perf_counter())
        if len(stamps) > warmup and "actor" in row:
            by_actor[row["actor"]] += 1

    with tempfile.TemporaryDirectory() as run_dir:
        env = make_env(config.task, config.sim, config.env)
        if actors == 0:
            trainer = Trainer(env, config.model, config.learning, Path(run_dir), "cpu")
        else:
            trainer = ActorLearner(env, partial(make_env, config.task, config.sim, config.env), config.model,
                                   dataclasses.replace(config.learning, actors=actors), Path(run_dir), device="cpu")
        trainer.run(warmup + iterations, on_iteration)
        env.close()
    seconds = stamps[-1] - stamps[warmup - 1]
    return {"actors": actors, "steps_timed": iterations, "seconds": round(seconds, 2),
            "steps_per_s": round(iterations / seconds, 3), "steps_by_actor": dict(sorted(by_actor.items()))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=10, help="evaluation trials per setting (default 10)")
    parser.add_argument("--iterations", type=int, default=100, help="timed acting steps per setting (default 100)")
    parser.add_argument("--warmup", type=int, default=10, help="steps before the timing starts (default 10)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="a configuration override on top of the CPU preset (repeatable)")
    parser.add_argument("--record", default="scaling", help="results file name (default scaling)")
    args = parser.parse_args()
    if args.warmup < 1 or args.iterations < 1 or args.trials < 3:
        raise SystemExit("--iterations and --warmup must be >= 1, --trials >= 3")
    config = load_config("cpu", [*TASK, "learning.checkpoint_every=1000000", *args.overrides])
    with ray_session(2):  # started once, before any timing
        evaluation = [time_evaluation(config, args.trials, workers) for workers in (1, 2)]
        acting = [time_acting(config, actors, args.iterations, args.warmup) for actors in (0, 1, 2)]
    results = {
        "task": "block-stacking, goal height 2, CPU preset" + (f", {args.overrides}" if args.overrides else ""),
        "evaluation": evaluation,
        "evaluation_speedup_2_workers": round(evaluation[1]["trials_per_minute"] / evaluation[0]["trials_per_minute"],
                                              2),
        "same_metrics": evaluation[0]["metrics"] == evaluation[1]["metrics"],
        "acting": acting,
        "acting_speedup_2_actors_over_1": round(acting[2]["steps_per_s"] / acting[1]["steps_per_s"], 2),
        "note": "acting with actors = 0 is the one-process trainer (no Ray); Ray's local cluster has 2 CPUs",
    }
    print(write(args.record, results))


if __name__ == "__main__":
    main()
