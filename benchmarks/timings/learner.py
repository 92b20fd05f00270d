"""Time the learner: one decision (all rotations of the allowed networks), one learning step and one whole
training iteration (decide, learn, act), at the CPU and paper presets, the networks on the CPU (a GPU's:
``benchmarks.timings.gpu``).

    python -m benchmarks.timings.learner [--repeats 5] [--paper-repeats 2] [--consecutive 100] [--trained RUN_DIR]

Target (issue: the learner): at most 0.3 s a whole iteration at the CPU preset on 2 cores, judged on the mean
over --consecutive iterations in a row (trial resets included), not on the median of single steps.
Writes benchmarks/results/learner.json.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from benchmarks.common import write
from romannet.config import load_config
from romannet.envs import ManipulationEnv
from romannet.learning.agent import decide
from romannet.learning.checkpoint import load_checkpoint
from romannet.learning.trainer import Trainer
from romannet.sim.actions import PixelAction
from romannet.tasks import make_task


def time_preset(preset: str, repeats: int, consecutive: int, trained: Path | None = None) -> dict[str, float]:
    """``trained``: a run directory whose latest weights the timed learner starts from (a trained agent ends
    trials in a few actions, so trial resets weigh more in its iterations than in an untrained one's)."""
    config = load_config(preset, ["task.name='block-stacking'", "task.goal_height=4"])
    env = ManipulationEnv(make_task("block-stacking", goal_height=4), sim=config.sim, rotations=config.env.rotations)
    with tempfile.TemporaryDirectory() as run_dir:
        trainer = Trainer(env, config.model, config.learning, Path(run_dir), "cpu")
        if trained is not None:
            trainer.model.load_state_dict(load_checkpoint(trained).model)
        rollout = trainer.rollout
        rollout.start_trial(0)
        allowed = env.allowed_primitives()
        decisions, learns, iterations = [], [], []
        for _ in range(repeats):
            start = time.perf_counter()
            decide(trainer.model, rollout.observation, trainer.agent.prev_q, allowed)
            decisions.append(time.perf_counter() - start)
            height = rollout.observation["height"]
            start = time.perf_counter()
            trainer.learning_step.learn(rollout.observation["color"], height, np.zeros_like(height),
                                        PixelAction("pick", 0, 10, 10), 1.0)
            learns.append(time.perf_counter() - start)
        for _ in range(repeats):
            start = time.perf_counter()
            trainer.step()
            iterations.append(time.perf_counter() - start)
        # A run's cost: consecutive iterations with everything they bring (trial resets, checkpoints excepted).
        start = time.perf_counter()
        for _ in range(consecutive):
            trainer.step()
        run_mean = (time.perf_counter() - start) / consecutive if consecutive else float("nan")
    env.close()
    return {
        "map": "{} x {}".format(*env.bench.grid.shape),
        "rotations": env.action_grid.rotations,
        "channels": config.model.channels,
        "decision_push_and_pick_s": statistics.median(decisions),
        "learning_step_s": statistics.median(learns),
        "iteration_s": statistics.median(iterations),
        "consecutive_iterations": consecutive,
        "mean_iteration_over_consecutive_s": run_mean,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--paper-repeats", type=int, default=2)
    parser.add_argument("--consecutive", type=int, default=100, help="CPU-preset iterations timed in a row")
    parser.add_argument("--trained", type=Path, help="CPU-preset run directory: also time its trained agent")
    args = parser.parse_args()
    torch.set_num_threads(2)
    results = {"cpu": time_preset("cpu", args.repeats, args.consecutive)}
    runs = ["cpu"]
    if args.trained is not None:
        results["cpu_trained"] = time_preset("cpu", args.repeats, args.consecutive, args.trained)
        results["cpu_trained"]["weights"] = str(args.trained)
        runs.append("cpu_trained")
    if args.paper_repeats:
        results["paper"] = time_preset("paper", args.paper_repeats, 0)
    results["target_cpu_iteration_s"] = 0.3
    results["cpu_meets_target"] = all(results[r]["mean_iteration_over_consecutive_s"] <= 0.3 for r in runs)
    for name, figures in results.items():
        print(name, figures)
    print("written", write("learner", results))


if __name__ == "__main__":
    main()
