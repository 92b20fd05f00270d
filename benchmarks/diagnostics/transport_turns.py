"""Whether the transport's turn agrees with the oracle's places: the check, on a task's own scenes, that a place's
label is the turn at which the pick's surroundings look like the place's after it.

    python -m benchmarks.diagnostics.transport_turns NAME --task T [--episodes N] [--preset P]

For each pick followed by a place in the oracle's episodes on the first N training seeds (0, 2, 4, ...), the
height map's ``crop x crop`` window around the pick cell before the pick is turned by each of the transport's R
turns (``romannet.models.transport.turned_windows``, the query's input; ``crop`` the preset's
``transporter.crop_px``) and compared with the window around the place cell in the height map after the place
(least squared difference, m^2). The label the learners train the place with is the place's rotation relative to
the pick's, ``(r_place - r_pick) mod R`` (``romannet.learning.imitation.labels``, on the sample as the learners
take it): where the transport's turns and the labels agree, the best turn is the label, or the label plus half a
turn for an object that looks the same turned so (``at_label``, ``at_label_plus_half_turn``); a wrong sense of
turning shows as ``at_minus_label``. The windows hold the rest of the scene too, which does not move with the
object, so on a crowded task a few best turns may be elsewhere (``elsewhere``). Per place: the seed, the step, the
label, the best turn and the difference at both, with the mean
over all turns. Writes benchmarks/results/transport-turns-NAME.json.
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np
import torch

from benchmarks.common import write
from romannet.config import default_preset, load_config
from romannet.envs.policies import make_scripted_policy
from romannet.evaluation.factory import make_env
from romannet.learning.demos import play, split_seed
from romannet.learning.imitation import DemoSample, labels
from romannet.models.transport import turned_windows
from romannet.sim.actions import PRIMITIVES

PICK, PLACE = PRIMITIVES.index("pick"), PRIMITIVES.index("place")


def oracle_places(env: Any, seed: int) -> list[tuple[int, DemoSample, np.ndarray]]:
    """(step, sample, height map after the place) of each pick followed by a place in the oracle's episode from
    ``seed`` (training split): the sample as the learners take it (the pre-pick maps and the two actions, each
    (rotation, row, column)), the map (H, W) in metres."""
    steps = list(play(env, make_scripted_policy("oracle", env), seed, "train"))
    return [(t, DemoSample(steps[t].observation["color"], steps[t].observation["height"],
                           (tuple(steps[t].action[1:]), tuple(steps[t + 1].action[1:]))),
             steps[t + 1].next_observation["height"])
            for t in range(len(steps) - 1) if steps[t].action[0] == PICK and steps[t + 1].action[0] == PLACE]


def place_turn(sample: DemoSample, after: np.ndarray, crop: int, rotations: int) -> dict[str, Any]:
    """The label (the learners' ``labels``: the place's rotation relative to the pick's), the best-matching turn
    and the squared differences (m^2) of one pick-place ``sample`` and the (H, W) height map after its place."""

    def windows(height: np.ndarray, cell: tuple[int, int], turns: int) -> torch.Tensor:
        return turned_windows(torch.from_numpy(height)[None, None].double(), torch.tensor([cell]), crop,
                              turns)[0, :, 0]

    (_, *pick_cell), (label, *place_cell) = labels(sample, rotations, rotate_pick=False)
    turned, placed = windows(sample.height, pick_cell, rotations), windows(after, place_cell, 1)[0]
    difference = ((turned - placed) ** 2).sum(dim=(1, 2)).numpy()
    best = int(np.argmin(difference))
    return {"label": int(label), "best": best, "difference_at_label": round(float(difference[label]), 6),
            "difference_at_best": round(float(difference[best]), 6),
            "mean_difference": round(float(difference.mean()), 6)}


def agreement(places: list[dict[str, Any]], rotations: int) -> dict[str, int]:
    """How many best turns are the label, the label plus half a turn, minus the label, or elsewhere."""
    counts = dict.fromkeys(("at_label", "at_label_plus_half_turn", "at_minus_label", "elsewhere"), 0)
    for place in places:
        label, best = place["label"], place["best"]
        if best == label:
            counts["at_label"] += 1
        elif rotations % 2 == 0 and best == (label + rotations // 2) % rotations:
            counts["at_label_plus_half_turn"] += 1
        elif best == (-label) % rotations:
            counts["at_minus_label"] += 1
        else:
            counts["elsewhere"] += 1
    return counts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("name", help="the record's name: benchmarks/results/transport-turns-NAME.json")
    parser.add_argument("--task", required=True)
    parser.add_argument("--episodes", type=int, default=10, help="oracle episodes, on training seeds 0, 2, 4, ...")
    parser.add_argument("--preset", help="the configuration preset (default: the task's)")
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    preset = args.preset or default_preset(args.task)
    config = load_config(preset, [("task.name", args.task)])
    rotations, crop = config.env.rotations, config.transporter.crop_px
    env = make_env(config.task, config.sim, config.env)
    places = []
    try:
        for k in range(args.episodes):
            seed = split_seed("train", k)
            for step, sample, after in oracle_places(env, seed):
                places.append({"seed": seed, "step": step, **place_turn(sample, after, crop, rotations)})
    finally:
        env.close()
    print(write(f"transport-turns-{args.name}", {
        "task": args.task, "preset": preset, "episodes": args.episodes, "rotations": rotations, "crop_px": crop,
        "places": len(places), **agreement(places, rotations), "per_place": places}))


if __name__ == "__main__":
    main()
