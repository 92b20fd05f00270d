"""Which disk a demonstration-trained towers-of-hanoi run's pick takes at each move of the optimal sequence, on the
demonstrations it learned and on held-out ones: whether the pick network tells the seven states apart.

    python -m benchmarks.diagnostics.hanoi_picks RUN [--heldout M] [--checkpoint I ...] [--name NAME]

RUN is a `romannet train-demos --task towers-of-hanoi` folder (either learner); the demonstrations and the held-out
set are ``heldout_loss``'s (the folder's first ``imitation.demos`` episodes, then its next M, default 20). The
oracle's demonstrations make the optimal moves, so a demonstration's k-th pick is move k of 7. For every checkpoint
asked for (default: the latest), each pick sample (unaugmented; dropout off, batch norm as
``imitation.decision_norm``) is scored by the run's pick network, and its cells are named by the colour the
colour map shows there, above the base and below the rods' tops: a disk's (``DISK_COLORS``, the nearest within
``COLOR_TOLERANCE``) or none. Per split and move:
the samples, the disk the move needs (the label cell's), how many greedy picks (the run's decision,
``greedy_cell``) fall on it, the softmax's mass on each disk's cells and elsewhere (summed over rotations), and the
median distance (mm) of the greedy pick and of the label from the nearest rod's axis (``greedy_mm_from_rod``,
``label_mm_from_rod``; a rod is a group of cells higher than ``ROD_LEVEL``, its axis their centre): the oracle
picks 22 mm or more from every rod's axis, and a pick nearer lets the cup meet the rod, or the cup above Ravens's
thin tip where the rod stands more than the tip's length above the disk, a disk alone on its rod (moves 3, 4, 6
and 7).
Two moves whose masses match although they need different disks are states the network cannot tell apart.
Writes benchmarks/results/hanoi-picks-NAME.json. Training seeds only.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from scipy import ndimage

from benchmarks.diagnostics.heldout_loss import checkpoints, diagnostic_main, heldout_trainer, trained_and_heldout
from romannet.config import load_config
from romannet.errors import RomannetError
from romannet.learning.imitation import ImitationTrainer, demo_sample, greedy_cell
from romannet.tasks.ravens.base import RAVENS_COLORS
from romannet.tasks.ravens.towers_of_hanoi import BASE_TOP, DISK_COLORS, ROD_TOP, TOWER_TOP

#: A cell is a disk's when it lies above the stand's base and below the rods' tops, and its colour (0-1 RGB) lies
#: this close to the disk's, nearest first. The rods' brown lies within it of the red disk's, hence the height; the
#: blurred edges lie beyond it, by a few cells' worth of mass.
COLOR_TOLERANCE = 0.35
DISK_LEVEL = BASE_TOP + 0.005  # m: above the base, below the lowest disk's top
NONE = "none"
ROD_LEVEL = (TOWER_TOP + ROD_TOP) / 2  # m: above the full tower's top, below the rods' tops


def disk_cells(color: np.ndarray, height: np.ndarray) -> np.ndarray:
    """(H, W) index into ``DISK_COLORS`` of each cell of the (H, W, 3) uint8 ``color`` and (H, W) ``height`` (m)
    maps, len(DISK_COLORS) for a cell of no disk."""
    palette = np.array([RAVENS_COLORS[name] for name in DISK_COLORS])
    distance = np.linalg.norm(color.astype(np.float64)[:, :, None, :] / 255.0 - palette, axis=-1)
    disk = (distance.min(-1) < COLOR_TOLERANCE) & (height > DISK_LEVEL) & (height < ROD_LEVEL)
    return np.where(disk, distance.argmin(-1), len(DISK_COLORS))


def rod_axes(height: np.ndarray) -> np.ndarray:
    """(K, 2) the (row, col) centres of the groups of cells of the (H, W) ``height`` map (m) above ``ROD_LEVEL``:
    the rods' axes."""
    rods = height > ROD_LEVEL
    groups, count = ndimage.label(rods)
    return np.array(ndimage.center_of_mass(rods, groups, range(1, count + 1))).reshape(-1, 2)


def move_scores(trainer: ImitationTrainer, steps: list[tuple[int, int]], cell_m: float) -> list[dict[str, Any]]:
    """Per move (1, 2, ...) of the samples at ``steps``: their count, the disk each needs, the greedy picks on it,
    the mean softmax mass per disk name (and ``NONE``) and the greedy pick's and the label's median distance from
    the nearest rod's axis (``cell_m``: the map's cell size, m)."""
    names = (*DISK_COLORS, NONE)
    cell_mm = 1000 * cell_m
    moves: dict[int, dict[str, Any]] = {}
    seen: dict[int, int] = {}
    from_rod: dict[int, dict[str, list[float]]] = {}
    with torch.no_grad():
        for k, t in steps:
            move = seen[k] = seen.get(k, 0) + 1
            sample = demo_sample(trainer.demos.episode(k), t, trainer.kind)
            logits, (_, row, col) = trainer.labelled_logits(sample)["pick"]
            _, picked_row, picked_col = greedy_cell(logits, trainer.imitation.decision)
            mass = torch.softmax(logits.float().reshape(-1), 0).reshape(logits.shape).sum(0).numpy()
            cells = disk_cells(sample.color, sample.height)
            entry = moves.setdefault(move, {"move": move, "samples": 0, "needed": {}, "on_needed_disk": 0,
                                            "mass": dict.fromkeys(names, 0.0)})
            needed = names[cells[row, col]]
            entry["samples"] += 1
            entry["needed"][needed] = entry["needed"].get(needed, 0) + 1
            entry["on_needed_disk"] += int(names[cells[picked_row, picked_col]] == needed)
            axes = rod_axes(sample.height)
            if len(axes):
                distances = from_rod.setdefault(move, {"greedy": [], "label": []})
                for who, cell in (("greedy", (picked_row, picked_col)), ("label", (row, col))):
                    distances[who].append(cell_mm * float(np.hypot(*(axes - cell).T).min()))
            for index, name in enumerate(names):
                entry["mass"][name] += float(mass[cells == index].sum())
    for move, entry in moves.items():
        entry["mass"] = {name: round(total / entry["samples"], 4) for name, total in entry["mass"].items()}
        for who in ("greedy", "label"):
            values = from_rod.get(move, {}).get(who)
            entry[f"{who}_mm_from_rod"] = round(float(np.median(values)), 1) if values else None
    return [moves[move] for move in sorted(moves)]


def score(run_dir: Path, heldout: int, iterations: list[int | None]) -> dict[str, Any]:
    """The run's checkpoints at ``iterations`` (None: the latest), each scored per move on the trained and the
    held-out demonstrations."""
    config = load_config(str(run_dir / "config.json"))
    if config.task.name != "towers-of-hanoi":
        raise RomannetError(f"{run_dir} learned {config.task.name}, not towers-of-hanoi")
    trainer = heldout_trainer(run_dir, config)
    trained, held = trained_and_heldout(trainer, heldout)
    return {"run": str(run_dir), "data": str(trainer.demos.folder), "learner": config.imitation.learner,
            "trained_demos": trainer.imitation.demos, "heldout_demos": heldout,
            "checkpoints": [{"iteration": iteration,
                             "trained": move_scores(trainer, trained, config.sim.heightmap.resolution),
                             "heldout": move_scores(trainer, held, config.sim.heightmap.resolution)}
                            for iteration in checkpoints(trainer, run_dir, iterations)]}


if __name__ == "__main__":
    diagnostic_main(__doc__.splitlines()[0], score, "hanoi-picks")
