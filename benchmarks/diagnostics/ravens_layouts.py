"""How often a Ravens task's first layout of a scene leaves no room, so that the scene is drawn again.

    python -m benchmarks.diagnostics.ravens_layouts [--seeds 1100] [--split train]

Resets every Ravens task on its split's first ``--seeds`` seeds (train: 0, 2, 4, ...; the Table V demonstrations
use the first 1,000 kept ones) on the task's own workbench (a layout's draws do not depend on the map's resolution),
counting the layouts each reset drew (``RavensTask.build`` calls; more than one where a layout raised ``NoRoom``).
No oracle runs and nothing is judged. Writes benchmarks/results/ravens-layouts.json: per task, the seeds drawn
again and the seconds taken.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

from benchmarks.common import ravens_tasks, write
from romannet.sim.workbench import Workbench
from romannet.tasks import make_task


def drawn_again(name: str, seeds: list[int]) -> list[int]:
    """The seeds among ``seeds`` whose reset of task ``name`` drew more than one layout."""
    task = make_task(name)
    layouts = []
    build = task.build
    task.build = lambda bench: layouts.append(bench.seed) or build(bench)
    with Workbench(task.default_workbench) as bench:
        for seed in seeds:
            bench.reset(seed)
            task.reset(bench)
    return sorted(seed for seed, count in Counter(layouts).items() if count > 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=1100)
    parser.add_argument("--split", choices=("train", "test"), default="train")
    args = parser.parse_args()
    seeds = list(range(args.split == "test", 2 * args.seeds, 2))
    rows = {}
    for name in ravens_tasks():
        started = time.perf_counter()
        again = drawn_again(name, seeds)
        rows[name] = {"seeds_drawn_again": again, "wall_time_s": round(time.perf_counter() - started, 1)}
        print(name, rows[name], flush=True)
    write("ravens-layouts", {"split": args.split, "seeds": args.seeds, "tasks": rows})


if __name__ == "__main__":
    main()
