"""Time the learner: one decision (all rotations of the allowed networks), one learning step and one whole
training iteration (decide, learn, act), at the CPU and paper presets.

    python benchmarks/learner.py [--repeats 5] [--paper-repeats 2]

Target (issue: the learner): at most 0.3 s a whole iteration at the CPU preset on 2 cores.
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

from record import write
from romannet.config import load_config
from romannet.envs import ManipulationEnv
from romannet.learning.trainer import Trainer, decide
from romannet.tasks import make_task


def time_preset(preset: str, repeats: int) -> dict[str, float]:
    config = load_config(preset, ["task.name='block-stacking'", "task.goal_height=4"])
    env = ManipulationEnv(make_task("block-stacking", goal_height=4), sim=config.sim, rotations=config.env.rotations)
    with tempfile.TemporaryDirectory() as run_dir:
        trainer = Trainer(env, config.model, config.learning, Path(run_dir))
        trainer.start_trial(0)
        allowed = env.allowed_primitives()
        decisions, learns, iterations = [], [], []
        for _ in range(repeats):
            start = time.perf_counter()
            decide(trainer.model, trainer.observation, trainer.prev_q, allowed)
            decisions.append(time.perf_counter() - start)
            height = trainer.observation["height"]
            start = time.perf_counter()
            trainer.learn(trainer.observation["color"], height, np.zeros_like(height), "pick", 0, 10, 10, 1.0)
            learns.append(time.perf_counter() - start)
        for _ in range(repeats):
            start = time.perf_counter()
            trainer.step()
            iterations.append(time.perf_counter() - start)
    env.close()
    return {
        "map": f"{env.bench.grid.size} x {env.bench.grid.size}",
        "rotations": env.rotations,
        "channels": config.model.channels,
        "decision_push_and_pick_s": statistics.median(decisions),
        "learning_step_s": statistics.median(learns),
        "iteration_s": statistics.median(iterations),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--paper-repeats", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(2)
    results = {"cpu": time_preset("cpu", args.repeats), "paper": time_preset("paper", args.paper_repeats)}
    results["target_cpu_iteration_s"] = 0.3
    results["cpu_meets_target"] = results["cpu"]["iteration_s"] <= 0.3
    for name in ("cpu", "paper"):
        print(name, results[name])
    print("written", write("learner", results))


if __name__ == "__main__":
    main()
