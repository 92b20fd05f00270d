"""Seconds per ``romannet train-demos`` step of each demonstration learner, side by side in one process.

    python -m benchmarks.timings.demo_step [--task place-red-in-green] [--episodes 2] [--steps 20]

Records ``--episodes`` oracle demonstrations of ``--task`` at the ravens-cpu preset (``romannet demos``) into a
temporary folder, then times ``--steps`` training steps (after 2 warm-up steps) of each learner on them, each from a
fresh run folder, the same settings otherwise: PAC-RoManNet's (PickNet and PlaceNet) as the preset sets it,
PAC-RoManNet's scoring every rotation in each step (``imitation.train_rotations = 0``, the step before that option),
the preset's in bfloat16 (``model.precision``: faster only where the machine record's ``bfloat16_units`` is true),
the preset's with the pick-centred PlaceNet (``imitation.place_condition = "pick-crop"``), that one after a pick
at yaw 0 (``imitation.rotate_pick = false``, Table V's pick-centred row), and the Transporter
learner (``--learner transporter``), also in bfloat16 (``transporter.precision``). Writes
benchmarks/results/demo-step.json: per learner the median and mean seconds per step and the median seconds of each
phase of a step (drawing a sample, forward, backward, optimiser), the every-rotation step's over the preset's (how
many times faster the preset's step is) and over the preset's in bfloat16, the preset's over the pick-centred
one's and over the row's, the Transporter's over the preset's, and the Transporter's over its bfloat16 one's.
``--tiny`` (a narrow network on a coarse map, 2 steps) checks the script in the test suite; ``--out`` writes the
record elsewhere.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from benchmarks.common import RESULTS, write
from romannet.config import load_config
from romannet.learning.demos import DemoFolder
from romannet.learning.imitation import task_kind
from romannet.learning.transporter import demo_trainer
from romannet.tasks import TASKS

PRESET = "ravens-cpu"
WARMUP = 2
#: Each learner timed: its ``imitation.learner`` and the overrides that make it.
LEARNERS = {"pac-romannet": ("pac-romannet", []),
            "pac-romannet-every-rotation": ("pac-romannet", ["imitation.train_rotations=0"]),
            "pac-romannet-bfloat16": ("pac-romannet", ["model.precision=bfloat16"]),
            "pac-romannet-pick-crop": ("pac-romannet", ["imitation.place_condition=pick-crop"]),
            "pac-romannet-pick-crop-yaw0": ("pac-romannet", ["imitation.place_condition=pick-crop",
                                                             "imitation.rotate_pick=false"]),
            "transporter": ("transporter", []),
            "transporter-bfloat16": ("transporter", ["transporter.precision=bfloat16"])}
TINY = ["model.channels=4", "transporter.channels=4", "transporter.crop_px=9", "imitation.place_crop_px=9",
        "sim.heightmap.resolution=0.025"]


def step_seconds(trainer: Any, steps: int) -> list[float]:
    """The wall seconds of each of ``steps`` training steps, after WARMUP untimed ones."""
    for _ in range(WARMUP):
        trainer.step()
    seconds = []
    for _ in range(steps):
        started = time.perf_counter()
        trainer.step()
        seconds.append(time.perf_counter() - started)
    return seconds


def phase_seconds(trainer: Any, samples: int) -> dict[str, float]:
    """Where a batch-1 step's time goes: the median wall seconds, over ``samples`` samples, of drawing and
    augmenting one (``sample``), of its networks' forward pass and losses (``forward``), of their backward pass
    (``backward``) and of the optimiser's step (``optimizer``). The trainer's own step does the same work in one."""
    phases: dict[str, list[float]] = {"sample": [], "forward": [], "backward": [], "optimizer": []}
    trainer.model.train()
    for _ in range(samples):
        trainer.optimizer.zero_grad()
        started = time.perf_counter()
        _, sample = trainer.sample()
        drawn = time.perf_counter()
        losses = trainer.losses(sample)
        forward = time.perf_counter()
        sum(losses.values()).backward()
        backward = time.perf_counter()
        trainer.optimizer.step()
        for name, (begin, end) in {"sample": (started, drawn), "forward": (drawn, forward),
                                   "backward": (forward, backward),
                                   "optimizer": (backward, time.perf_counter())}.items():
            phases[name].append(end - begin)
    return {name: statistics.median(values) for name, values in phases.items()}


def measure(task: str, episodes: int, steps: int, overrides: list[str], work: Path) -> dict[str, Any]:
    """Record the demonstrations into ``work`` and time each learner on them."""
    data = work / "demos"
    subprocess.run(["romannet", "demos", "--task", task, "--episodes", str(episodes), "--preset", PRESET,
                    "--out", str(data), *(item for o in overrides for item in ("--set", o))],
                   check=True, capture_output=True, text=True)
    demos = DemoFolder.open(data)
    kind = task_kind(TASKS[task].primitives)
    results: dict[str, Any] = {}
    for name, (learner, settings) in LEARNERS.items():
        config = load_config(PRESET, [f"task.name='{task}'", *overrides, *settings])
        imitation = replace(config.imitation, data=str(data), learner=learner, demos=episodes)
        out = work / f"run-{name}"
        trainer = demo_trainer(demos, config.model, config.transporter, imitation, out, kind, "cpu")
        seconds = step_seconds(trainer, steps)
        results[name] = {"steps": steps, "median_s": statistics.median(seconds), "mean_s": statistics.fmean(seconds),
                         "train_rotations": imitation.train_rotations,
                         "precision": (config.transporter if learner == "transporter" else config.model).precision,
                         "place_condition": imitation.place_condition, "rotate_pick": imitation.rotate_pick,
                         "phases_s": phase_seconds(trainer, steps)}
    preset = results["pac-romannet"]["median_s"]
    results["every_rotation_over_pac_romannet"] = results["pac-romannet-every-rotation"]["median_s"] / preset
    results["transporter_over_pac_romannet"] = results["transporter"]["median_s"] / preset
    results["every_rotation_over_pac_romannet_bfloat16"] = (results["pac-romannet-every-rotation"]["median_s"]
                                                            / results["pac-romannet-bfloat16"]["median_s"])
    results["pac_romannet_over_pick_crop"] = preset / results["pac-romannet-pick-crop"]["median_s"]
    results["pac_romannet_over_pick_crop_yaw0"] = preset / results["pac-romannet-pick-crop-yaw0"]["median_s"]
    results["transporter_over_transporter_bfloat16"] = (results["transporter"]["median_s"]
                                                        / results["transporter-bfloat16"]["median_s"])
    return results


def main(argv: list[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="place-red-in-green")
    parser.add_argument("--episodes", type=int, default=2, help="demonstrations recorded (default 2)")
    parser.add_argument("--steps", type=int, default=20, help="timed steps of each learner (default 20)")
    parser.add_argument("--tiny", action="store_true", help="a tiny size, to check the script")
    parser.add_argument("--out", type=Path, default=RESULTS, help="the record's folder (default benchmarks/results)")
    args = parser.parse_args(argv)
    overrides = TINY if args.tiny else []
    steps = 2 if args.tiny else args.steps
    with tempfile.TemporaryDirectory() as work:
        results = measure(args.task, args.episodes, steps, overrides, Path(work))
    record = {"task": args.task, "preset": PRESET, "overrides": overrides, "episodes": args.episodes,
              "warmup_steps": WARMUP, **results}
    path = write("demo-step", record, folder=args.out)
    print(f"{path}: {results}")
    return path


if __name__ == "__main__":
    main()
