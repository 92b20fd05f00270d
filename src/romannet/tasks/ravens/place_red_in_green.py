"""place-red-in-green: 1-3 green bowls (fixtures), 1 to as many red blocks (4 cm) as bowls, and up to 10
distractors (Ravens's: blocks of any colour but red, green ones too, and bowls of any colour but green, red ones
too); put every red block in a different green bowl.

Credit: 1 / n per red block inside a green bowl, whatever its yaw: its centre within 0.05 m in xy of the
bowl's centre (Ravens's tolerance for this task; the bowl's wall keeps a block that close). 10 pick-and-place
pairs at most.
"""

from __future__ import annotations

from romannet.sim.workbench import Workbench
from romannet.tasks.ravens.base import RAVENS_COLORS, Goal, NoRoom, PoseGoal, RavensTask, planar_pose
from romannet.tasks.ravens.objects import BLOCK, BOWL

#: Distractors tried; one that finds no room is left out.
DISTRACTORS = 10
_DISTRACTOR_BLOCK_COLORS = tuple(name for name in RAVENS_COLORS if name != "red")
_DISTRACTOR_BOWL_COLORS = tuple(name for name in RAVENS_COLORS if name != "green")
_IN_BOWL = 0.05  # m


class PlaceRedInGreen(RavensTask):
    """Red blocks into green bowls."""

    name = "place-red-in-green"
    max_steps = 10
    revision = 3  # 2: Ravens's distractor colours (green blocks and red bowls among them); 3: Ravens's red

    def build(self, bench: Workbench) -> list[Goal]:
        rng = bench.rng
        bowl_count = int(rng.integers(1, 4))
        block_count = int(rng.integers(1, bowl_count + 1))
        bowls = [self.add_fixture(bench, BOWL, RAVENS_COLORS["green"]) for _ in range(bowl_count)]
        blocks = [self.add_object(bench, BLOCK, RAVENS_COLORS["red"]) for _ in range(block_count)]
        if None in bowls or None in blocks:
            raise NoRoom(f"{self.name}: no room for the bowls and blocks")
        for _ in range(DISTRACTORS):
            is_block = rng.random() < 0.5
            names = _DISTRACTOR_BLOCK_COLORS if is_block else _DISTRACTOR_BOWL_COLORS
            color = RAVENS_COLORS[names[int(rng.integers(len(names)))]]
            if is_block:
                self.add_object(bench, BLOCK, color)
            else:
                self.add_fixture(bench, BOWL, color)
        targets = [planar_pose(bench, bowl) for bowl in bowls]
        return [PoseGoal(blocks, targets, reward=1.0, symmetry=0.0, tolerance=_IN_BOWL)]
