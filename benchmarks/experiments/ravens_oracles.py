"""The oracle's scores on every Ravens task: the proof that each is solvable in our physics (target: a mean
reward of at least 0.95).

    python -m benchmarks.experiments.ravens_oracles [--runs 20] [--only NAME ...] [--preset ravens-cpu] [--record NAME]

Runs ``romannet evaluate --policy oracle`` on each registered Ravens task (seeds 0 to runs - 1); writes
benchmarks/results/ravens-oracles.json (a row per task and preset, merged with the rows already there) and
each evaluation's folder under out/benchmarks/ravens-oracles/.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from benchmarks.common import RESULTS, ravens_tasks, write

RAVENS = ravens_tasks()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--only", nargs="*", choices=RAVENS, help="run only these (default: all)")
    parser.add_argument("--preset", default="ravens-cpu", help="ravens-cpu (default) or ravens")
    parser.add_argument("--record", default="ravens-oracles", help="results file name (default ravens-oracles)")
    args = parser.parse_args()
    previous = RESULTS / f"{args.record}.json"
    for name in args.only or RAVENS:
        out = Path("out/benchmarks/ravens-oracles") / f"{name}-{args.preset}"
        command = ["romannet", "evaluate", "--task", name, "--policy", "oracle", "--runs", str(args.runs),
                   "--preset", args.preset, "--seed", "0", "--out", str(out), "--json", "--overwrite"]
        started = time.perf_counter()
        metrics = json.loads(subprocess.run(command, check=True, capture_output=True, text=True).stdout)
        row = {
            "command": " ".join(command), "wall_time_s": round(time.perf_counter() - started, 1),
            **{key: metrics[key] for key in ("runs", "mean_reward", "success_rate", "pick_success_rate",
                                             "action_efficiency")},
        }
        print(name, json.dumps(row), file=sys.stderr)
        # Read the file again just before writing: other runs (other tasks, other presets) may have added rows.
        results = json.loads(previous.read_text())["results"] if previous.exists() else {}
        write(args.record, {**results, f"{name} ({args.preset})": row})


if __name__ == "__main__":
    main()
