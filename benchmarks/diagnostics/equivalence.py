"""Proof that a refactor changed no behaviour: the same commands, run on an earlier commit and on this tree, write
the same files, apart from wall-clock times.

The commands are a training run (stacking to 2, CPU preset, a fixed seed), an evaluation of
``pretrained:block-stacking`` and one of the oracle, a small demonstrations folder and a ``train-demos`` run on it.
The earlier commit is checked out in a temporary git worktree and run from its own ``src``; both trees run with
one torch thread on the same machine, so the floating-point work is the same.

    python -m benchmarks.diagnostics.equivalence --before b168c33
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from benchmarks.common import write

REPO = Path(__file__).resolve().parent.parent.parent
# Keys that hold wall-clock seconds, which differ between any two runs; everything else must be identical.
WALL_KEYS = frozenset({"wall_time_s"})


def commands(iterations: int, runs: int, demo_iterations: int) -> dict[str, tuple[list[str], str]]:
    """name -> (romannet arguments, the output file compared), in the order they run (train-demos reads the
    demonstrations folder that ``demos`` writes)."""
    stack = ["--task", "block-stacking", "--goal-height", "2", "--preset", "cpu"]
    ravens = ["--task", "place-red-in-green", "--preset", "ravens-cpu"]
    return {
        "train": ([
            "train", *stack, "--iterations", str(iterations), "--seed", "0", "--out", "{out}/train"],
            "train/log.jsonl"),
        "evaluate-pretrained": ([
            "evaluate", *stack, "--policy", "pretrained:block-stacking", "--runs", str(runs), "--seed", "1001",
            "--out", "{out}/evaluate-pretrained"], "evaluate-pretrained/trials.jsonl"),
        "evaluate-oracle": ([
            "evaluate", *stack, "--policy", "oracle", "--runs", str(runs), "--seed", "1001",
            "--out", "{out}/evaluate-oracle"], "evaluate-oracle/trials.jsonl"),
        "demos": ([
            "demos", *ravens, "--episodes", "2", "--out", "{out}/demos"], "demos/index.json"),
        "train-demos": ([
            "train-demos", *ravens, "--demos", "2", "--data", "{out}/demos", "--iterations", str(demo_iterations),
            "--seed", "0", "--out", "{out}/train-demos"], "train-demos/log.jsonl"),
    }


def without_wall_times(value: Any) -> Any:
    """``value`` (parsed JSON) with every wall-clock entry removed, at any depth."""
    if isinstance(value, dict):
        return {key: without_wall_times(item) for key, item in value.items() if key not in WALL_KEYS}
    if isinstance(value, list):
        return [without_wall_times(item) for item in value]
    return value


def normalised_lines(path: Path) -> list[str]:
    """The JSON (one document) or JSON Lines file at ``path``, one canonical line per document, wall times
    removed; a demonstrations index also drops the folder path it was recorded into."""
    text = path.read_text(encoding="utf-8")
    documents = [json.loads(text)] if path.suffix == ".json" else [json.loads(line) for line in text.splitlines()
                                                                     if line.strip()]
    lines = []
    for document in documents:
        document = without_wall_times(document)
        if isinstance(document, dict) and "config" in document:  # the index names its own folder's paths
            document = {**document, "config": without_paths(document["config"])}
        lines.append(json.dumps(document, sort_keys=True))
    return lines


def without_paths(config: Any) -> Any:
    """A saved configuration without the entries naming the folders of this run (they differ between trees)."""
    if isinstance(config, dict):
        return {key: without_paths(item) for key, item in config.items() if key != "data"}
    return config


def run_tree(src: Path, out: Path, plan: dict[str, tuple[list[str], str]]) -> dict[str, list[str]]:
    """Run every command of ``plan`` with the package in ``src``; returns name -> normalised lines."""
    env = {**os.environ, "PYTHONPATH": str(src), "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    results = {}
    for name, (arguments, compared) in plan.items():
        arguments = [argument.replace("{out}", str(out)) for argument in arguments]
        command = [sys.executable, "-c", "import sys, torch; torch.set_num_threads(1); "
                   "from romannet.cli import main; sys.exit(main(sys.argv[1:]))", *arguments]
        print(f"[{src.parent.name}] romannet {' '.join(arguments)}", flush=True)
        subprocess.run(command, env=env, check=True, stdout=subprocess.DEVNULL)
        results[name] = normalised_lines(out / compared)
    return results


def first_difference(before: list[str], after: list[str]) -> str | None:
    """Where two normalised files first differ, in words; None when they are the same."""
    for index, (old, new) in enumerate(zip(before, after, strict=False)):
        if old != new:
            return f"line {index + 1}: before {old[:300]} / after {new[:300]}"
    if len(before) != len(after):
        return f"{len(before)} lines before, {len(after)} after"
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", required=True, help="the earlier commit (any git revision)")
    parser.add_argument("--iterations", type=int, default=300, help="training iterations (default 300)")
    parser.add_argument("--runs", type=int, default=5, help="trials per evaluation (default 5)")
    parser.add_argument("--demo-iterations", type=int, default=10, help="train-demos iterations (default 10)")
    parser.add_argument("--keep", type=Path, help="copy both trees' outputs here (to look into a difference)")
    parser.add_argument("--record", default="equivalence", help="the result's name in benchmarks/results")
    args = parser.parse_args()
    plan = commands(args.iterations, args.runs, args.demo_iterations)
    before_commit = subprocess.run(["git", "rev-parse", args.before], cwd=REPO, check=True, capture_output=True,
                                   text=True).stdout.strip()
    with tempfile.TemporaryDirectory() as scratch:
        worktree = Path(scratch) / "before"
        subprocess.run(["git", "worktree", "add", "--detach", str(worktree), before_commit], cwd=REPO, check=True,
                       capture_output=True)
        try:
            before = run_tree(worktree / "src", Path(scratch) / "out-before", plan)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(worktree)], cwd=REPO, check=True)
        after = run_tree(REPO / "src", Path(scratch) / "out-after", plan)
        if args.keep is not None:
            for side in ("out-before", "out-after"):
                shutil.copytree(Path(scratch) / side, args.keep / side, dirs_exist_ok=True)
    comparisons = {}
    for name, (_, compared) in plan.items():
        difference = first_difference(before[name], after[name])
        comparisons[name] = {
            "file": compared, "lines": len(after[name]), "same": difference is None, "difference": difference,
            "sha256": hashlib.sha256("\n".join(after[name]).encode()).hexdigest(),
        }
        print(f"{name:20s} {compared:36s} {'same' if difference is None else 'DIFFERENT: ' + difference}")
    after_commit = subprocess.run(["git", "describe", "--always", "--dirty"], cwd=REPO, check=True,
                                  capture_output=True, text=True).stdout.strip()
    path = write(args.record, {"before": before_commit, "after": after_commit, "torch_threads_per_command": 1,
                               "all_same": all(entry["same"] for entry in comparisons.values()),
                               "compared": comparisons})
    print(f"written to {path}")
    if not all(entry["same"] for entry in comparisons.values()):
        sys.exit(1)


if __name__ == "__main__":
    main()
