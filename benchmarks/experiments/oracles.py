"""The oracles' scores on every simulated task: the proof that each task is solvable in our physics.

    python -m benchmarks.experiments.oracles [--runs 30] [--only NAME ...] [--record NAME]

Runs ``romannet evaluate --policy oracle`` (CPU preset) for clutter removal with 10 and 30 objects, the 11
challenging arrangements and block stacking to heights 2-5; writes benchmarks/results/oracles.json and each
evaluation's folder under out/benchmarks/oracles/.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from benchmarks.common import RESULTS, write

CASES = {
    "clutter-10": ["--task", "clutter-removal", "--objects", "10"],
    "clutter-30": ["--task", "clutter-removal", "--objects", "30"],
    "arrangements": ["--task", "challenging-arrangements"],
    **{f"stack-{h}": ["--task", "block-stacking", "--goal-height", str(h)] for h in (2, 3, 4, 5)},
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=30)
    parser.add_argument("--only", nargs="*", choices=sorted(CASES), help="run only these (default: all)")
    parser.add_argument("--record", default="oracles", help="results file name (default oracles)")
    args = parser.parse_args()
    previous = RESULTS / f"{args.record}.json"
    results = json.loads(previous.read_text())["results"] if previous.exists() else {}
    for name in args.only or CASES:
        out = Path("out/benchmarks/oracles") / name
        command = ["romannet", "evaluate", *CASES[name], "--policy", "oracle", "--runs", str(args.runs),
                   "--preset", "cpu", "--seed", "0", "--out", str(out), "--json", "--overwrite"]
        started = time.perf_counter()
        metrics = json.loads(subprocess.run(command, check=True, capture_output=True, text=True).stdout)
        results[name] = {"command": " ".join(command), "wall_time_s": round(time.perf_counter() - started, 1),
                         **{k: metrics[k] for k in ("runs", "completion_rate", "pick_success_rate",
                                                    "action_efficiency", "cases_fully_completed")}}
        if name == "arrangements":
            results[name]["cases"] = metrics["cases"]
        print(name, json.dumps(results[name]), file=sys.stderr)
        write(args.record, results)


if __name__ == "__main__":
    main()
