"""The benchmarks' one shared helper module: writing results (every file says the machine, the command and the
date that made it), reading a training log, timing a resumable training run, and the Ravens tasks' names."""

from __future__ import annotations

import datetime
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from romannet.files import whole_lines
from romannet.learning.checkpoint import checkpoint_iteration
from romannet.learning.runs import LOG_NAME, run_time
from romannet.provenance import machine

RESULTS = Path(__file__).parent / "results"


def command() -> str:
    """The command running, as typed: ``python -m MODULE ARGS`` for a module run with ``-m`` (whose ``sys.argv[0]``
    is its file's absolute path), ``python SCRIPT ARGS`` otherwise."""
    spec = getattr(sys.modules["__main__"], "__spec__", None)
    program = ["-m", spec.name] if spec is not None and spec.name else sys.argv[:1]
    return " ".join(["python", *program, *sys.argv[1:]])


def write(name: str, results: dict[str, Any], folder: Path = RESULTS) -> Path:
    """Write ``results`` to ``folder``/<name>.json (benchmarks/results by default) with the machine, command and
    date."""
    folder.mkdir(parents=True, exist_ok=True)
    record = {
        "benchmark": name,
        "command": command(),
        "date": datetime.date.today().isoformat(),
        "machine": machine(),
        "results": results,
    }
    path = folder / f"{name}.json"
    path.write_text(json.dumps(record, indent=2) + "\n")
    return path


def cpu_name(machine: dict[str, Any]) -> str:
    """A record's CPU as a table prints it: the model name and, where recorded, its family and model numbers."""
    return f"{machine['cpu']} ({machine['cpu_id']})" if machine.get("cpu_id") else machine["cpu"]


def read_log(run_dir: Path) -> list[dict[str, Any]]:
    """The rows of a training run's log (``run_dir/log.jsonl``), one per iteration."""
    text = whole_lines((run_dir / LOG_NAME).read_text())  # a last row cut off mid-write is no row
    return [json.loads(line) for line in text.splitlines() if line.strip()]


def timed_training(command: list[str], run_dir: Path, iterations: int) -> float:
    """Run a training ``command`` (``romannet train`` / ``train-demos``, ``--out run_dir``) to ``iterations``, or
    to its time limit (``train-demos --minutes``), resuming a stopped run; returns its wall seconds summed over all
    the parts run so far.

    The seconds are kept in ``run_dir/wall_time.json``, rewritten every minute, so a part that is killed between
    checkpoints still counts (to the minute). A run that stopped at its time limit is resumed too, and stops at
    once unless the command's limit is higher now. Raises ``subprocess.CalledProcessError`` if the command fails
    and ``RuntimeError`` if it stops before ``iterations`` otherwise than at its time limit.
    """
    clock = run_dir / "wall_time.json"
    spent = json.loads(clock.read_text())["training_s"] if clock.exists() else 0.0
    if checkpoint_iteration(run_dir) < iterations:
        run_dir.mkdir(parents=True, exist_ok=True)
        # a run that stopped before its first checkpoint starts afresh
        resume = ["--resume"] if checkpoint_iteration(run_dir) > 0 else ["--overwrite"]
        started = time.monotonic()
        process = subprocess.Popen([*command, *resume])
        while True:
            try:
                process.wait(timeout=60)
                break
            except subprocess.TimeoutExpired:
                clock.write_text(json.dumps({"training_s": spent + time.monotonic() - started}))
        spent += time.monotonic() - started
        clock.write_text(json.dumps({"training_s": spent}))
        if process.returncode != 0:
            raise subprocess.CalledProcessError(process.returncode, [*command, *resume])
    if checkpoint_iteration(run_dir) < iterations and not run_time(run_dir)[1]:
        raise RuntimeError(f"{run_dir}: training stopped before {iterations} iterations; run again to resume")
    return spent


def ravens_tasks() -> list[str]:
    """The registered Ravens tasks' names, sorted."""
    from romannet.tasks import TASKS  # here, not at the top: it loads pybullet, which most callers do not need

    return sorted(name for name, task in TASKS.items() if task.suite == "ravens")
