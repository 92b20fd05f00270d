"""Where a demonstration-trained PickNet picks: on its own demonstration, and on the test split's scenes.

    python -m benchmarks.diagnostics.pick_diagnostic --task assembling-kits
                                                     --run runs/table5/assembling-kits-demos1 [--seeds 10]

For a `train-demos` run folder: PickNet's best-scored pick (rotation, row, column) on the first observation of the
run's first demonstration beside the oracle's pick there; then, on the first ``--seeds`` odd test seeds (the Ravens
test split, as Table V's evaluation resets them), the best-scored pick, the height map at that cell (m) and its
distance from the map's edge (cells), with the demonstration's own picks' distances for comparison. The picks are
the policy's own (``DemonstrationPolicy.act`` with nothing held), as the evaluation makes them. Writes
benchmarks/results/pick-diagnostic-TASK.json.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from benchmarks.common import write
from romannet.config import load_config
from romannet.evaluation.factory import make_env
from romannet.evaluation.policies import DemonstrationPolicy
from romannet.learning.demos import DemoFolder
from romannet.sim import PRIMITIVES

PICK = PRIMITIVES.index("pick")


def edge_distance(row: int, col: int, shape: tuple[int, int]) -> int:
    """Cells from (row, col) to the nearest edge of a (H, W) map."""
    return min(row, col, shape[0] - 1 - row, shape[1] - 1 - col)


def best_pick(policy: DemonstrationPolicy, observation: dict[str, Any]) -> tuple[int, int, int]:
    """The policy's greedy pick (rotation, row, column) for an observation with nothing held."""
    return policy.act({**observation, "holding": False}, {}).cell


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", required=True)
    parser.add_argument("--run", type=Path, required=True, help="a train-demos run folder")
    parser.add_argument("--seeds", type=int, default=10, help="test seeds 1, 3, 5, ... to reset")
    args = parser.parse_args()
    config = load_config(str(args.run / "config.json"))
    env = make_env(config.task, config.sim, config.env)
    policy = DemonstrationPolicy.from_run(args.run, env)
    policy.reset(0)
    episode = DemoFolder.open(Path(config.imitation.data)).episode(0)
    shape = episode.height.shape[1:]
    demo_picks = [tuple(int(v) for v in a[1:]) for a in episode.actions if a[0] == PICK]
    learned = best_pick(policy, {"color": episode.color[0], "height": episode.height[0]})
    tests = []
    for seed in range(1, 2 * args.seeds, 2):
        observation, _ = env.reset(seed=seed, options={"mode": "test"})
        rotation, row, col = best_pick(policy, observation)
        tests.append({"seed": seed, "pick": [rotation, row, col],
                      "height_m": round(float(observation["height"][row, col]), 4),
                      "edge_distance_cells": edge_distance(row, col, shape)})
        print(tests[-1], flush=True)
    near = sum(t["edge_distance_cells"] <= 5 for t in tests)
    results = {
        "task": args.task, "run": str(args.run), "map": list(shape), "demonstration_seed": episode.seed,
        "demonstration_first_pick": list(demo_picks[0]), "learned_pick_on_it": list(learned),
        "learned_equals_oracle": tuple(learned) == demo_picks[0],
        "demonstration_picks_edge_distance_cells": [edge_distance(r, c, shape) for _, r, c in demo_picks],
        "test_picks": tests, "test_picks_within_5_cells_of_edge": near,
    }
    print({k: v for k, v in results.items() if k != "test_picks"})
    print("written", write(f"pick-diagnostic-{args.task}", results))


if __name__ == "__main__":
    main()
