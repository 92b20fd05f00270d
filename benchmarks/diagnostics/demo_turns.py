"""How far each place of a demonstrations folder turns the gripper from its pick: the place's rotation minus the
pick's, in degrees within [-180, 180), for each pick followed by its place.

    python -m benchmarks.diagnostics.demo_turns NAME FOLDER [--episodes N]

That turn is the place rotation the Transporter and the pick-centred row learn (relative to the pick's). An oracle
that turns an object the lesser way round keeps it within a quarter turn plus half a rotation step for an object
that looks the same turned half a turn (``beyond_quarter_turn`` counts the others), and a rule that turned it by
up to three quarters of a turn shows as turns beyond. Counts per turn (degrees) in ``histogram``. Writes
benchmarks/results/demo-turns-NAME.json.
"""

from __future__ import annotations

import argparse
import itertools
from collections import Counter
from pathlib import Path
from typing import Any

from benchmarks.common import write
from romannet.errors import RomannetError
from romannet.learning.demos import DemoFolder
from romannet.sim.actions import PRIMITIVES


def place_turns(folder: DemoFolder, episodes: int | None = None) -> list[list[int]]:
    """Each of the first ``episodes`` (default all) demonstrations' place turns (degrees), in step order."""
    rotations = folder.rotations
    step = 360 // rotations
    pick, place = PRIMITIVES.index("pick"), PRIMITIVES.index("place")
    turns = []
    for k in range(len(folder) if episodes is None else min(episodes, len(folder))):
        actions = folder.episode(k).actions
        episode = []
        for before, after in itertools.pairwise(actions):
            if before[0] == pick and after[0] == place:
                episode.append((int(after[1] - before[1]) * step + 180) % 360 - 180)
        turns.append(episode)
    return turns


def summary(folder: DemoFolder, turns: list[list[int]]) -> dict[str, Any]:
    """The record: the folder's task and revision, the turns, their histogram and the count beyond a quarter turn
    plus half a rotation step."""
    limit = 90 + 180 / folder.rotations
    flat = [turn for episode in turns for turn in episode]
    return {
        "folder": folder.folder.as_posix(),
        "task": folder.index["task"],
        "task_revision": folder.index.get("task_revision", 1),
        "rotations": folder.rotations,
        "episodes": len(turns),
        "places": len(flat),
        "beyond_quarter_turn": sum(abs(turn) > limit for turn in flat),
        "histogram": {str(turn): count for turn, count in sorted(Counter(flat).items())},
        "turns": turns,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("name", help="the record's name")
    parser.add_argument("folder", type=Path, help="a demonstrations folder (romannet demos --out)")
    parser.add_argument("--episodes", type=int, help="the first N episodes only (default: all)")
    args = parser.parse_args()
    if args.episodes is not None and args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    try:
        folder = DemoFolder.open(args.folder)
        results = summary(folder, place_turns(folder, args.episodes))
    except RomannetError as exc:
        raise SystemExit(f"error: {exc}") from None
    print(write(f"demo-turns-{args.name}", results))


if __name__ == "__main__":
    main()
