"""Learning PAC-RoManNet from demonstrations (the paper's Ravens-10 study, Table V), one iteration at a time.

The policy is two of PAC-RoManNet's GR-ConvNets: PickNet and PlaceNet. Each training sample is one pick-and-place
of the oracle: a pick step that the oracle followed with a place step (the Ravens tasks' actions, like the
paper's tasks', are one primitive a step). Samples are drawn uniformly over all those of the first N
demonstrations. Each iteration, top to bottom:

1. draw ``batch_size`` samples (and, with ``shift_px``, translate each one's maps and both labels together);
2. PickNet scores every pixel of the pre-pick observation (every rotation too with ``rotate_pick``); the loss is
   the softmax cross-entropy over all (rotation x row x column) logits against the oracle's pick as a one-hot
   label, as Transporter Networks train theirs;
3. PlaceNet scores every pixel and rotation of the same pre-pick observation, fed PickNet's map at the picked
   rotation as its previous-action Q input (the paper's conditioning on the previous action); the same
   cross-entropy against the oracle's place;
4. one Adam step on the mean over the samples of the sum of the two losses.

Choices the paper leaves open, made here:

* The place network sees the pre-pick observation, as Transporter's transport module: the picked object is still
  in view there (after the pick it is in the gripper, out of the height map or lifted), and it is what PickNet
  scored, so the two maps are aligned.
* The previous-action Q input is PickNet's logits at the picked rotation as ``exp(q - max q)``: its softmax
  rescaled to peak 1, in (0, 1] whatever scale the logits drift to (the trial-and-error learner's Q values stay
  in [0, 1] by construction; cross-entropy logits do not). It enters detached, as in every PAC-RoManNet.
* PickNet's own previous-action input is zeros (as at the start of a trial): only the place is conditioned.
* Rotations: ``rotate_pick = False`` (default) scores the pick at yaw 0 only, which a suction cup needs (the
  Ravens tasks; Transporter's attention module is unrotated too). The held object then turns with the gripper, so
  the place is learned at the rotation relative to the oracle's pick, ``(r_place - r_pick) mod R``, and placing
  at that rotation after a yaw-0 pick leaves the object as the oracle left it. ``rotate_pick = True`` scores and
  labels every rotation of both (a parallel-jaw gripper, e.g. block stacking), with absolute rotations.
* Augmentation: none by default; ``shift_px`` translates the observation and both labels by up to that many
  cells each way, within the map (the uncovered band reads as empty: colour 0 and height 0 m). Transporter also
  rotates; the maps here may be rectangular, which rotation by anything but 180 degrees would not keep.
* Batch norm: the learning step runs in training mode (batch 1: the statistics of the one observation, across
  its rotations); decisions use ``decision_norm`` as the trial-and-error learner does.
* Only pick-then-place pairs are learned; pushes (sweeping-piles' sweeps among them), and picks that the oracle
  did not follow with a place, are not.

Checkpoints hold the weights, Adam's state and the random generators, so a resumed run continues exactly as an
uninterrupted one (the samples are drawn from a generator whose state is checkpointed).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from romannet.errors import RomannetError
from romannet.learning.checkpoint import Checkpoint, load_checkpoint, save_checkpoint
from romannet.learning.config import ImitationConfig, ModelConfig
from romannet.learning.demos import DemoFolder, Episode
from romannet.learning.runs import LOG_NAME, IterativeRun, truncate_log
from romannet.models import PACRoManNet
from romannet.sim import PRIMITIVES

PICK, PLACE = PRIMITIVES.index("pick"), PRIMITIVES.index("place")


@dataclass(frozen=True)
class PickPlaceSample:
    """One pick-then-place of a demonstration: the pre-pick observation and the two executed actions."""

    color: np.ndarray  # (H, W, 3) uint8
    height: np.ndarray  # (H, W) float32 metres
    pick: tuple[int, int, int]  # (rotation, row, column)
    place: tuple[int, int, int]


def build_pick_place_model(model: ModelConfig, rotations: int) -> PACRoManNet:
    """PickNet and PlaceNet, R rotations as the environment's action grid."""
    return PACRoManNet(channels=model.channels, rotations=rotations, use_prev_q=model.use_prev_q,
                       primitives=("pick", "place"), dropout=model.dropout)


def pixel_cross_entropy(logits: Tensor, rotation: int, row: int, col: int) -> Tensor:
    """Softmax cross-entropy over every cell of ``logits`` (R, H, W) against a one-hot label at [rotation, row, col].

    ``logsumexp(logits) - logits[rotation, row, col]``, a scalar in nats.
    """
    _, h, w = logits.shape
    return torch.logsumexp(logits.reshape(-1), 0) - logits.reshape(-1)[(rotation * h + row) * w + col]


def pick_q_input(pick_map: Tensor) -> Tensor:
    """PlaceNet's previous-action input from PickNet's (H, W) logits at the picked rotation: exp(q - max q)."""
    pick_map = pick_map.detach()
    return torch.exp(pick_map - pick_map.max())


def pick_maps(model: PACRoManNet, color: Tensor, height: Tensor, rotate_pick: bool) -> Tensor:
    """PickNet's logits (B, R', H, W) for (B, H, W, 3) colour and (B, H, W) height: R' = R, or 1 (yaw 0)."""
    if rotate_pick:
        return model(color, height, None, ("pick",))["pick"]
    return model.forward_rotation(color, height, None, "pick", 0)[:, None]


def place_maps(model: PACRoManNet, color: Tensor, height: Tensor, pick_q: Tensor) -> Tensor:
    """PlaceNet's logits (B, R, H, W), conditioned on (B, H, W) ``pick_q_input`` maps."""
    return model(color, height, pick_q, ("place",))["place"]


def labels(sample: PickPlaceSample, rotations: int, rotate_pick: bool) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """The (rotation, row, column) labels of PickNet's and PlaceNet's maps (see the module's rotation choice)."""
    if rotate_pick:
        return sample.pick, sample.place
    (pick_rotation, *pick_cell), (place_rotation, *place_cell) = sample.pick, sample.place
    return (0, *pick_cell), ((place_rotation - pick_rotation) % rotations, *place_cell)


def translate(sample: PickPlaceSample, shift_px: int, rng: np.random.Generator) -> PickPlaceSample:
    """The sample moved by a uniform random (rows, columns) offset of at most ``shift_px``, labels kept in the map."""
    h, w = sample.height.shape
    rows, cols = (sample.pick[1], sample.place[1]), (sample.pick[2], sample.place[2])
    dy = int(rng.integers(max(-shift_px, -min(rows)), min(shift_px, h - 1 - max(rows)) + 1))
    dx = int(rng.integers(max(-shift_px, -min(cols)), min(shift_px, w - 1 - max(cols)) + 1))

    def move(a: np.ndarray) -> np.ndarray:
        out = np.zeros_like(a)
        out[max(dy, 0) : h + min(dy, 0), max(dx, 0) : w + min(dx, 0)] = a[max(-dy, 0) : h - max(dy, 0),
                                                                          max(-dx, 0) : w - max(dx, 0)]
        return out

    (pr, pi, pj), (qr, qi, qj) = sample.pick, sample.place
    return PickPlaceSample(move(sample.color), move(sample.height), (pr, pi + dy, pj + dx), (qr, qi + dy, qj + dx))


def pick_place_steps(demos: DemoFolder, count: int) -> list[tuple[int, int]]:
    """(episode, step) of every pick followed by a place in the first ``count`` demonstrations."""
    steps = []
    for k, entry in enumerate(demos.index["episodes"][:count]):
        primitives = entry["primitives"]
        steps += [(k, t) for t in range(len(primitives) - 1) if primitives[t : t + 2] == ["pick", "place"]]
    return steps


def pick_place_sample(episode: Episode, t: int) -> PickPlaceSample:
    """The pick at step ``t`` and the place at step t + 1, each (rotation, row, column), on the pre-pick maps."""
    pick, place = (tuple(int(v) for v in episode.actions[s, 1:]) for s in (t, t + 1))
    return PickPlaceSample(episode.color[t], episode.height[t], pick, place)


class ImitationTrainer(IterativeRun):
    """Learning PickNet and PlaceNet from the first ``config.demos`` demonstrations of ``demos``, into ``run_dir``."""

    def __init__(self, demos: DemoFolder, model: ModelConfig, config: ImitationConfig, run_dir: Path) -> None:
        if len(demos) < config.demos:
            raise RomannetError(f"{demos.folder} holds {len(demos)} demonstrations, fewer than the {config.demos} "
                                f"asked for: record more with `romannet demos --episodes {config.demos}`")
        demos.check_files(config.demos)
        self.demos, self.config, self.run_dir = demos, config, run_dir
        self.steps = pick_place_steps(demos, config.demos)
        if not self.steps:
            raise RomannetError(f"the first {config.demos} demonstrations in {demos.folder} hold no pick followed "
                                "by a place, which is all this learner learns from")
        torch.manual_seed(config.seed)
        self.model = build_pick_place_model(model, demos.rotations)
        self.optimizer = torch.optim.Adam(self.model.parameters(), lr=config.learning_rate)
        self.rng = np.random.default_rng([config.seed, 2])
        self.iteration = 0

    def sample(self) -> tuple[tuple[int, int], PickPlaceSample]:
        """A uniformly drawn pick-and-place, (episode, step), and its (augmented) sample."""
        k, t = self.steps[int(self.rng.integers(len(self.steps)))]
        sample = pick_place_sample(self.demos.episode(k), t)
        if self.config.shift_px:
            sample = translate(sample, self.config.shift_px, self.rng)
        return (k, t), sample

    def losses(self, sample: PickPlaceSample) -> tuple[Tensor, Tensor]:
        """PickNet's and PlaceNet's cross-entropy on one sample, with gradients."""
        color, height = torch.from_numpy(sample.color)[None], torch.from_numpy(sample.height)[None]
        pick_label, place_label = labels(sample, self.demos.rotations, self.config.rotate_pick)
        picks = pick_maps(self.model, color, height, self.config.rotate_pick)[0]
        places = place_maps(self.model, color, height, pick_q_input(picks[pick_label[0]])[None])[0]
        return pixel_cross_entropy(picks, *pick_label), pixel_cross_entropy(places, *place_label)

    def step(self) -> dict[str, Any]:
        """One Adam step on ``batch_size`` samples; returns the iteration's log row."""
        self.model.train()
        self.optimizer.zero_grad()
        drawn, pick_total, place_total = [], 0.0, 0.0
        for _ in range(self.config.batch_size):
            where, sample = self.sample()
            pick_loss, place_loss = self.losses(sample)
            ((pick_loss + place_loss) / self.config.batch_size).backward()
            drawn.append(list(where))
            pick_total, place_total = pick_total + float(pick_loss.detach()), place_total + float(place_loss.detach())
        self.optimizer.step()
        n = self.config.batch_size
        row = {"iteration": self.iteration, "samples": drawn, "pick_loss": pick_total / n,
               "place_loss": place_total / n, "loss": (pick_total + place_total) / n}
        self.iteration += 1
        return row

    def scalars(self, row: dict[str, Any]) -> dict[str, float]:
        """The TensorBoard scalars of one iteration's log row."""
        return {f"train/{key}": row[key] for key in ("loss", "pick_loss", "place_loss")}

    def summary(self, row: dict[str, Any]) -> str:
        """The progress bar's text after one iteration."""
        return f"pick loss {row['pick_loss']:.2f}  place loss {row['place_loss']:.2f}"

    def save(self) -> Path:
        """Write a checkpoint of everything needed to continue exactly."""
        state = {"iteration": self.iteration, "rng": self.rng.bit_generator.state}
        checkpoint = Checkpoint(iteration=self.iteration, model=self.model.state_dict(),
                                optimizer=self.optimizer.state_dict(), arrays={}, state=state,
                                torch_rng=torch.get_rng_state())
        return save_checkpoint(self.run_dir, checkpoint)

    def resume(self) -> None:
        """Continue from the latest checkpoint in ``run_dir``."""
        checkpoint = load_checkpoint(self.run_dir, expected_model=self.model.state_dict())
        self.model.load_state_dict(checkpoint.model)
        self.optimizer.load_state_dict(checkpoint.optimizer)
        self.rng.bit_generator.state = checkpoint.state["rng"]
        self.iteration = int(checkpoint.state["iteration"])
        torch.set_rng_state(checkpoint.torch_rng)
        truncate_log(self.run_dir / LOG_NAME, self.iteration)
