"""Resident memory of a long CPU-preset training run: the replay buffer is bounded, so memory must level off.

    python -m benchmarks.timings.memory [--run runs/memory-10k] [--iterations 10000]

Runs (or resumes, when the run folder holds a checkpoint) `romannet train --task block-stacking --goal-height 2
--preset cpu --seed 1 --iterations N --device cpu --out RUN` in a subprocess and samples its resident set size (VmRSS of
/proc/PID/status) every 30 s with the iteration reached, appending to RUN/rss.jsonl so that a run interrupted
and resumed across sessions keeps every part's samples. When the run is complete it writes
benchmarks/results/memory-10k.json. Target (issue: the learner): under 4 GiB over 10,000 iterations.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import subprocess
import time
from pathlib import Path

from benchmarks.common import write
from romannet.learning.checkpoint import checkpoint_iteration

SAMPLE_EVERY_S = 30
TARGET_MIB = 4096


def rss_mib(pid: int) -> float | None:
    """Resident set size of process ``pid`` in MiB (None once it has exited)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def iterations_logged(run: Path) -> int:
    log = run / "log.jsonl"
    if not log.exists():
        return 0
    with log.open("rb") as handle:
        return sum(1 for _ in handle)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, default=Path("runs/memory-10k"))
    parser.add_argument("--iterations", type=int, default=10_000)
    args = parser.parse_args()
    command = ["romannet", "train", "--task", "block-stacking", "--goal-height", "2", "--preset", "cpu", "--seed", "1",
               "--iterations", str(args.iterations), "--device", "cpu", "--out", str(args.run)]
    samples = args.run / "rss.jsonl"
    if checkpoint_iteration(args.run) < args.iterations:
        resume = ["--resume"] if checkpoint_iteration(args.run) > 0 else ["--overwrite"]
        args.run.mkdir(parents=True, exist_ok=True)
        process = subprocess.Popen([*command, *resume])
        segment = f"from {checkpoint_iteration(args.run)}"
        while process.poll() is None:
            rss = rss_mib(process.pid)
            if rss is not None:
                with samples.open("a") as handle:
                    handle.write(json.dumps({"time": time.strftime("%Y-%m-%d %H:%M:%S"), "segment": segment,
                                             "iteration": iterations_logged(args.run), "rss_mib": round(rss, 1)})
                                 + "\n")
            with contextlib.suppress(subprocess.TimeoutExpired):
                process.wait(timeout=SAMPLE_EVERY_S)
        if process.returncode != 0 or checkpoint_iteration(args.run) < args.iterations:
            raise SystemExit(f"training stopped at {checkpoint_iteration(args.run)}; run again to resume")
    rows = [json.loads(line) for line in samples.read_text().splitlines() if line.strip()]
    peak = max(row["rss_mib"] for row in rows)
    config = json.loads((args.run / "config.json").read_text())
    write("memory-10k", {
        "train_command": " ".join(command), "iterations": args.iterations,
        "replay_capacity": config["learning"]["replay_capacity"], "channels": config["model"]["channels"],
        "segments": sorted({row["segment"] for row in rows}), "max_rss_mib": peak, "target_mib": TARGET_MIB,
        "meets_target": peak < TARGET_MIB, "rss_samples": rows})
    print(f"peak resident memory {peak:.0f} MiB over {args.iterations} iterations (target < {TARGET_MIB} MiB)")


if __name__ == "__main__":
    main()
