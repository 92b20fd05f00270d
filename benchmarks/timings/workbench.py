"""Time the workbench: render + height map, and one primitive, at the CPU and paper presets.

    python -m benchmarks.timings.workbench [--repeats 10]

Target (issue: the simulated workbench): at the CPU preset, render + height map + one primitive under 0.15 s
on 2 cores. Writes benchmarks/results/workbench.json.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from benchmarks.common import write
from romannet.config import load_config
from romannet.sim.workbench import Workbench


def time_preset(preset: str, repeats: int) -> dict[str, float]:
    observe, pick, push, total = [], [], [], []
    config = load_config(preset).sim
    for seed in range(repeats):
        with Workbench(config, seed=seed) as bench:
            bench.drop_random(10)  # leaves the observation stale: the first observe() renders
            start = time.perf_counter()
            height = bench.observe().height
            rendered = time.perf_counter()
            row, col = np.unravel_index(np.argmax(height), height.shape)
            x, y = bench.grid.cell_center(int(row), int(col))
            bench.pick(x, y, 0.0)  # renders the map after the pick too, as every primitive does
            picked = time.perf_counter()
            if bench.held_object() is not None:
                bench.remove(bench.held_object())
            push_start = time.perf_counter()
            bench.push(x - 0.08, y, 0.0)
            pushed = time.perf_counter()
        observe.append(rendered - start)
        pick.append(picked - rendered)
        push.append(pushed - push_start)
        total.append(picked - start)
    return {
        "render_and_heightmap_s": statistics.median(observe),
        "pick_including_its_render_s": statistics.median(pick),
        "push_including_its_render_s": statistics.median(push),
        "render_heightmap_and_pick_s": statistics.median(total),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    results = {}
    for preset in ("cpu", "paper"):
        results[preset] = time_preset(preset, args.repeats)
        print(preset, {k: round(v, 4) for k, v in results[preset].items()})
    results["target_cpu_s"] = 0.15
    results["cpu_meets_target"] = math.isfinite(results["cpu"]["render_heightmap_and_pick_s"]) and (
        results["cpu"]["render_heightmap_and_pick_s"] < 0.15
    )
    print("written", write("workbench", results))


if __name__ == "__main__":
    main()
