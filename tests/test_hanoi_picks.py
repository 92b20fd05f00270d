"""The towers-of-hanoi pick diagnostic (benchmarks/diagnostics/hanoi_picks.py): per move of the optimal sequence,
which disk a demonstration-trained run's pick lands on."""

import numpy as np
import pytest

from benchmarks.diagnostics import hanoi_picks
from romannet.cli import main
from romannet.errors import RomannetError
from romannet.tasks.ravens.base import RAVENS_COLORS
from romannet.tasks.ravens.towers_of_hanoi import BASE_TOP, DISK_COLORS, ROD_TOP, TOWER_TOP, hanoi_moves

TINY = ["--set", "transporter.channels=4", "--set", "imitation.checkpoint_every=2", "--learner", "transporter"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A Transporter run of 2 iterations that learned from the first of 2 towers-of-hanoi demonstrations."""
    root = tmp_path_factory.mktemp("hanoi")
    data, out = root / "demos", root / "run"
    assert main(["demos", "--task", "towers-of-hanoi", "--episodes", "2", "--out", str(data)]) == 0
    assert main(["train-demos", "--task", "towers-of-hanoi", *TINY, "--demos", "1", "--data", str(data),
                 "--iterations", "2", "--out", str(out)]) == 0
    return out


def test_cells_are_named_by_the_disk_colour_they_show_above_the_base():
    color = np.zeros((2, 3, 3), dtype=np.uint8)
    color[:] = np.round(np.array(RAVENS_COLORS["grey"]) * 255)
    height = np.full((2, 3), BASE_TOP + 0.01, dtype=np.float32)
    color[0, 0] = np.round(np.array(RAVENS_COLORS["brown"]) * 255)  # a rod's top: near the red disk's colour
    height[0, 0] = ROD_TOP
    color[0, 1] = np.round(np.array(RAVENS_COLORS["yellow"]) * 255)
    color[1, 2] = np.round(np.array(RAVENS_COLORS["red"]) * 255 * 0.9)  # a shaded red
    color[1, 0] = np.round(np.array(RAVENS_COLORS["green"]) * 255)
    height[1, 0] = 0.0  # on the table: not a disk
    assert hanoi_picks.disk_cells(color, height).tolist() == [[3, 1, 3], [3, 3, 0]]


def test_the_rods_axes_are_the_centres_of_the_cells_above_the_full_tower():
    height = np.full((6, 8), BASE_TOP + 0.01, dtype=np.float32)
    height[1:3, 1:3] = ROD_TOP  # a rod over four cells
    height[4, 6] = ROD_TOP  # one over one
    height[4, 2] = TOWER_TOP  # the full tower's top
    assert hanoi_picks.rod_axes(height).tolist() == [[1.5, 1.5], [4.0, 6.0]]


def test_each_move_names_the_disk_the_optimal_sequence_moves(run):
    results = hanoi_picks.score(run, 1, [None])
    (checkpoint,) = results["checkpoints"]
    assert checkpoint["iteration"] == 2 and results["learner"] == "transporter"
    needed = [DISK_COLORS[disk] for disk, _ in hanoi_moves(3, 0, 1, 2)]
    for split in ("trained", "heldout"):
        moves = checkpoint[split]
        assert [m["move"] for m in moves] == list(range(1, 8))
        assert [m["needed"] for m in moves] == [{name: 1} for name in needed], "the label's disk, move by move"
        for m in moves:
            assert 0 <= m["on_needed_disk"] <= m["samples"] == 1
            assert sum(m["mass"].values()) == pytest.approx(1.0, abs=1e-3)
            # the oracle's picks keep 22 mm from every rod's axis, on disks of radius 30 to 40 mm
            assert 22 <= m["label_mm_from_rod"] <= 40, "the label's distance from the nearest rod's axis"
            assert m["greedy_mm_from_rod"] is not None


def test_too_few_demonstrations_for_the_held_out_set_are_refused(run):
    with pytest.raises(RomannetError, match="fewer than the 1 learned plus 5 held out"):
        hanoi_picks.score(run, 5, [None])
