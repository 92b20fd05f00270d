"""The held-out loss diagnostic of demonstration-trained runs (benchmarks/diagnostics/heldout_loss.py)."""

import math

import numpy as np
import pytest
import torch

from benchmarks.diagnostics import heldout_loss
from romannet.cli import main
from romannet.config import load_config
from romannet.errors import RomannetError
from romannet.learning.checkpoint import load_checkpoint
from romannet.learning.demos import DemoFolder
from romannet.learning.imitation import demo_sample, demo_steps, greedy_cell, pick_q_input, pixel_cross_entropy

TASK = ["--task", "block-stacking", "--goal-height", "2", "--set", "env.rotations=4"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A run that learned from the first 2 of 3 recorded demonstrations with a sampled softmax of 2 rotations."""
    root = tmp_path_factory.mktemp("heldout")
    data, out = root / "demos", root / "run"
    assert main(["demos", *TASK, "--episodes", "3", "--out", str(data)]) == 0
    assert main(["train-demos", *TASK, "--set", "model.channels=4", "--set", "imitation.train_rotations=2",
                 "--set", "imitation.checkpoint_every=2", "--set", "imitation.keep_at=[2]", "--demos", "2",
                 "--data", str(data), "--iterations", "4", "--out", str(out)]) == 0
    return out


def full_scores(run_dir, iteration, steps):
    """Pick and place cross-entropies over all 4 rotations, and their decisions' (cell distance to the label,
    rotation right), each a mean over ``steps``, computed here from the run's own networks."""
    trainer = heldout_loss.heldout_trainer(run_dir, load_config(str(run_dir / "config.json")))
    trainer.model.load_state_dict(load_checkpoint(run_dir, iteration=iteration).model)
    trainer.model.train()  # batch norm as the run's decisions (decision_norm "batch"), dropout off
    for module in trainer.model.modules():
        if isinstance(module, torch.nn.Dropout):
            module.eval()
    scores = {"pick": [], "place": []}
    with torch.no_grad():
        for k, t in steps:
            sample = demo_sample(trainer.demos.episode(k), t, "pick-place")
            color, height = torch.from_numpy(sample.color)[None], torch.from_numpy(sample.height)[None]
            pick, place = sample.actions
            pick_map = trainer.model(color, height, None, ("pick",))["pick"][0]
            assert pick_map.shape[0] == 4
            place_map = trainer.model(color, height, pick_q_input(pick_map[pick[0]])[None], ("place",))["place"][0]
            for name, logits, (rotation, row, col) in (("pick", pick_map, pick), ("place", place_map, place)):
                decided = greedy_cell(logits, "position-first")
                scores[name].append((float(pixel_cross_entropy(logits, rotation, row, col)),
                                     math.hypot(decided[1] - row, decided[2] - col), float(decided[0] == rotation)))
    return {name: [sum(column) / len(steps) for column in zip(*rows, strict=True)] for name, rows in scores.items()}


def test_the_held_out_loss_scores_every_rotation_of_the_unlearned_demonstrations(run):
    results = heldout_loss.score(run, 1, [2, None])
    steps = demo_steps(DemoFolder.open(run.parent / "demos"), 3, "pick-place")
    trained, held = [s for s in steps if s[0] < 2], [s for s in steps if s[0] == 2]
    assert (results["trained_samples"], results["heldout_samples"]) == (len(trained), len(held)) and held
    assert results["train_rotations"] == 2
    assert [c["iteration"] for c in results["checkpoints"]] == [2, 4]
    for checkpoint in results["checkpoints"]:
        for split, where in (("trained", trained), ("heldout", held)):
            expected = full_scores(run, checkpoint["iteration"], where)
            for name, (loss, cell_error, right_rotation) in expected.items():
                assert checkpoint[split][name] == pytest.approx(loss, rel=1e-5)
                terms = checkpoint["split"][split][name]  # the position's and the rotation's terms sum to it
                assert terms["position"] > 0 and terms["rotation"] > 0
                assert terms["position"] + terms["rotation"] == pytest.approx(checkpoint[split][name], rel=1e-9)
                decisions = checkpoint["decisions"][split][name]
                assert decisions["mean_cell_error"] == pytest.approx(cell_error)
                assert decisions["right_rotation"] == pytest.approx(right_rotation)
                assert decisions["median_cell_error"] >= 0


def test_more_held_out_demonstrations_than_the_folder_holds_are_refused_in_one_line(run):
    with pytest.raises(RomannetError, match=r"holds 3 demonstrations, fewer than the 2 learned plus 5 held out"):
        heldout_loss.score(run, 5, [None])


def test_a_transporter_run_is_scored_with_its_own_networks(run, tmp_path):
    out = tmp_path / "transporter"
    assert main(["train-demos", *TASK, "--learner", "transporter", "--set", "transporter.channels=4",
                 "--demos", "2", "--data", str(run.parent / "demos"), "--iterations", "1", "--out", str(out)]) == 0
    checkpoint = heldout_loss.score(out, 1, [None])["checkpoints"][0]
    assert checkpoint["iteration"] == 1
    for split in ("trained", "heldout"):  # a PAC-RoManNet built for these weights would have been refused
        assert set(checkpoint[split]) == {"pick", "place"} and all(v > 0 for v in checkpoint[split].values())
        terms = checkpoint["split"][split]
        assert terms["pick"]["rotation"] == 0.0  # the attention scores one yaw: the pick's loss is its position's
        assert terms["pick"]["position"] == pytest.approx(checkpoint[split]["pick"], rel=1e-9)


def test_the_places_errors_split_at_the_median_pick_to_place_distance():
    # columns: position and rotation terms, cell error, right rotation, pick-to-place distance (cells)
    rows = np.array([[0, 0, 1.0, 1, 5.0], [0, 0, 3.0, 1, 10.0], [0, 0, 8.0, 0, 40.0], [0, 0, 12.0, 0, 60.0],
                     [0, 0, 2.0, 1, 7.0]])
    split = heldout_loss.errors_by_span(rows)
    assert split == {"median_span_cells": 10.0, "near": {"samples": 3, "median_cell_error": 2.0},
                     "far": {"samples": 2, "median_cell_error": 10.0}}
