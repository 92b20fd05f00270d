"""A demonstration-trained run's cross-entropy on demonstrations it never learned from, beside the same on those it
did: a smoother signal than 30 episodes' success for choosing a learner's settings, and the measure of
over-fitting (the gap between the two) and under-fitting (both high).

    python -m benchmarks.diagnostics.heldout_loss RUN [--heldout M] [--checkpoint I [--checkpoint J ...]] [--name NAME]

RUN is a `romannet train-demos` folder; its saved configuration names the learner, the networks and the
demonstrations folder (``imitation.data``), whose first ``imitation.demos`` episodes it learned from. The held-out
set is the folder's next M episodes (default 20; record them first with `romannet demos --episodes N+M`, which
adds the training split's next seeds). For every checkpoint asked for (default: the latest), every sample of both
sets (each pick followed by a place, or each push; unaugmented) is scored as the run's decisions score it (dropout
off, batch norm as ``imitation.decision_norm``), and the loss is the softmax cross-entropy over every rotation and
cell, whatever ``imitation.train_rotations`` the run trained with, so that runs of different sampled softmaxes
compare. Writes benchmarks/results/heldout-loss-NAME.json (NAME: the run folder's name): per checkpoint, each
network's mean loss in nats on the trained and the held-out samples, the same split into the position's term and
the rotation's given the position (``split``: which of the two a learner memorises or misses), how far the
decisions land from the labels (``decisions``: cells, and the share at the label's rotation; the place's on the
demonstrated pick, and split at the median distance from the pick to the place, ``by_span``), and their counts.
Training seeds only: the demonstrations folder is the training split.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from benchmarks.common import write
from romannet.config import RunConfig, load_config
from romannet.errors import RomannetError
from romannet.learning.agent import decision_mode
from romannet.learning.checkpoint import load_checkpoint
from romannet.learning.demos import DemoFolder
from romannet.learning.imitation import (
    NETWORKS,
    ImitationTrainer,
    cross_entropy_split,
    demo_sample,
    demo_steps,
    greedy_cell,
    task_kind,
)
from romannet.learning.transporter import demo_trainer
from romannet.tasks import TASKS


def heldout_trainer(run_dir: Path, config: RunConfig) -> ImitationTrainer:
    """The run's learner, built from its saved configuration ``config`` on the CPU, scoring every rotation
    (``train_rotations = 0``); its weights are a checkpoint's once ``score`` loads one."""
    imitation = replace(config.imitation, train_rotations=0)
    return demo_trainer(DemoFolder.open(Path(imitation.data)), config.model, config.transporter, imitation, run_dir,
                        task_kind(TASKS[config.task.name].primitives), "cpu")


def sample_scores(trainer: ImitationTrainer, steps: list[tuple[int, int]]) -> dict[str, np.ndarray]:
    """Each network's scores of the samples at ``steps`` ((episode, step) each), one row a sample: the position's
    and the rotation-given-position's terms of its full cross-entropy (nats, ``cross_entropy_split``), then the
    distance (cells) from the decision's cell to the label's and whether the decision's rotation is the label's
    (1 or 0; the decision as the run's policy makes it, ``greedy_cell`` by ``imitation.decision``), and the
    distance (cells) from the sample's first labelled cell (the pick's, or the push's) to its last (the place's,
    or the push's again: 0)."""
    rows: dict[str, list[list[float]]] = {name: [] for name in NETWORKS[trainer.kind]}
    with torch.no_grad():
        for k, t in steps:
            sample = demo_sample(trainer.demos.episode(k), t, trainer.kind)
            (_, first_row, first_col), (_, last_row, last_col) = sample.actions[0], sample.actions[-1]
            span = math.hypot(last_row - first_row, last_col - first_col)
            for name, (logits, (rotation, row, col)) in trainer.labelled_logits(sample).items():
                position, rotation_term = cross_entropy_split(logits.float(), rotation, row, col)
                decided_rotation, decided_row, decided_col = greedy_cell(logits, trainer.imitation.decision)
                rows[name].append([float(position), float(rotation_term),
                                   math.hypot(decided_row - row, decided_col - col),
                                   float(decided_rotation == rotation), span])
    return {name: np.array(values, dtype=np.float64) for name, values in rows.items()}


def errors_by_span(rows: np.ndarray) -> dict[str, Any]:
    """The decisions' median cell error of the samples whose pick-to-place distance (``sample_scores``' last
    column) is at most the median distance (``near``) and of the others (``far``), with that median (cells) and
    each half's count: a network that cannot see the pick from the place scores the far places worse."""
    span = rows[:, 4]
    split = float(np.median(span))
    halves = {"near": rows[span <= split], "far": rows[span > split]}
    return {"median_span_cells": split,
            **{half: {"samples": len(part), "median_cell_error": float(np.median(part[:, 2])) if len(part) else None}
               for half, part in halves.items()}}


def checkpoint_losses(trainer: ImitationTrainer, iteration: int, trained: list[tuple[int, int]],
                      held: list[tuple[int, int]]) -> dict[str, Any]:
    """One checkpoint's entry of the record, for the ``trained`` and the ``held`` samples: each network's mean full
    loss (``trained``, ``heldout``), its split (``split``: position, rotation) and its decisions' errors
    (``decisions``: the mean and median cell distance to the label, the share at the label's rotation)."""
    entry: dict[str, Any] = {"iteration": iteration, "split": {}, "decisions": {}}
    for split, steps in (("trained", trained), ("heldout", held)):
        scores = sample_scores(trainer, steps)
        entry[split] = {name: float(rows[:, :2].sum(1).mean()) for name, rows in scores.items()}
        entry["split"][split] = {name: {"position": float(rows[:, 0].mean()), "rotation": float(rows[:, 1].mean())}
                                 for name, rows in scores.items()}
        entry["decisions"][split] = {name: {"mean_cell_error": float(rows[:, 2].mean()),
                                            "median_cell_error": float(np.median(rows[:, 2])),
                                            "right_rotation": float(rows[:, 3].mean()),
                                            **({"by_span": errors_by_span(rows)} if name == "place" else {})}
                                     for name, rows in scores.items()}
    return entry


def trained_and_heldout(trainer: ImitationTrainer, heldout: int) -> tuple[list[tuple[int, int]], list[tuple[int, int]]]:
    """The (episode, step) samples of the demonstrations the run learned (the folder's first ``imitation.demos``)
    and of the ``heldout`` after them."""
    trained_count = trainer.imitation.demos
    if len(trainer.demos) < trained_count + heldout:
        raise RomannetError(f"{trainer.demos.folder} holds {len(trainer.demos)} demonstrations, fewer than the "
                            f"{trained_count} learned plus {heldout} held out: record more with `romannet demos "
                            f"--episodes {trained_count + heldout}`")
    steps = demo_steps(trainer.demos, trained_count + heldout, trainer.kind)
    held = [(k, t) for k, t in steps if k >= trained_count]
    if not held:
        raise RomannetError(f"the {heldout} held-out demonstrations of {trainer.demos.folder} hold no sample")
    return [(k, t) for k, t in steps if k < trained_count], held


def checkpoints(trainer: ImitationTrainer, run_dir: Path, iterations: list[int | None]) -> Iterator[int]:
    """Load each checkpoint of ``iterations`` (None: the latest) into the trainer's networks, in decision mode, and
    yield its iteration."""
    decision_mode(trainer.model, trainer.imitation.decision_norm)
    for iteration in iterations:
        checkpoint = load_checkpoint(run_dir, expected_model=trainer.model.state_dict(), iteration=iteration)
        trainer.model.load_state_dict(checkpoint.model)
        yield checkpoint.iteration


def score(run_dir: Path, heldout: int, iterations: list[int | None]) -> dict[str, Any]:
    """The trained and held-out losses of the run's checkpoints at ``iterations`` (None: the latest)."""
    config = load_config(str(run_dir / "config.json"))
    trainer = heldout_trainer(run_dir, config)
    trained, held = trained_and_heldout(trainer, heldout)
    return {"run": str(run_dir), "data": str(trainer.demos.folder), "trained_demos": trainer.imitation.demos,
            "heldout_demos": heldout, "trained_samples": len(trained), "heldout_samples": len(held),
            "train_rotations": config.imitation.train_rotations,
            "checkpoints": [checkpoint_losses(trainer, iteration, trained, held)
                            for iteration in checkpoints(trainer, run_dir, iterations)]}


def diagnostic_main(description: str, score: Callable[[Path, int, list[int | None]], dict[str, Any]],
                    prefix: str) -> None:
    """The command line of a diagnostic of RUN's checkpoints on its learned and held-out demonstrations: ``score``
    (run, held out, iterations)'s results written as benchmarks/results/PREFIX-NAME.json."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("run", type=Path)
    parser.add_argument("--heldout", type=int, default=20, help="demonstrations held out (the folder's next M)")
    parser.add_argument("--checkpoint", type=int, action="append", help="a kept checkpoint's iteration")
    parser.add_argument("--name", help="the record's name (default: the run folder's)")
    args = parser.parse_args()
    if args.heldout < 1:
        parser.error(f"--heldout must be >= 1, got {args.heldout}")
    try:
        results = score(args.run, args.heldout, args.checkpoint or [None])
    except RomannetError as exc:
        raise SystemExit(f"error: {exc}") from None
    print(write(f"{prefix}-{args.name or args.run.name}", results))


if __name__ == "__main__":
    diagnostic_main(__doc__.splitlines()[0], score, "heldout-loss")
