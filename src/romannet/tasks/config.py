"""Which task a run uses, with its options."""

from __future__ import annotations

from dataclasses import dataclass

from romannet.tasks.block_stacking import MAX_GOAL_HEIGHT
from romannet.typed_config import at_least, within


@dataclass(frozen=True)
class TaskConfig:
    """The task and its options (only the chosen task's options are used)."""

    name: str = "block-stacking"
    #: clutter removal: blocks dropped; bin picking: items in the bins.
    objects: int = 10
    #: block stacking: the goal stack height (2 to 5).
    goal_height: int = 4
    #: challenging arrangements: an arrangement file ("" = the 11 shipped cases).
    cases: str = ""
    #: clutter removal, training runs only: each trial drops its blocks over a square whose side is drawn
    #: uniformly between this fraction and all of the full drop region's side, at a random place inside it, so
    #: that a run trained on few blocks also meets piles as dense as a test's 30 (beyond the paper, whose drop
    #: region is fixed: 1). Evaluations always drop over the full region, the test scenes of the paper.
    train_drop_region: float = 1.0

    def __post_init__(self) -> None:
        # how many blocks the workspace holds is the run's check (romannet.config), which knows the workspace
        at_least(self, 1, "objects")
        within(self, 0.1, 1.0, "train_drop_region")
        within(self, 2, MAX_GOAL_HEIGHT, "goal_height")

    def options(self, training: bool = False) -> dict[str, object]:
        """Keyword options of the named task; ``training``: those of a training run's environment."""
        clutter = {"objects": self.objects} | ({"drop_region": self.train_drop_region} if training else {})
        return {"clutter-removal": clutter, "block-stacking": {"goal_height": self.goal_height},
                "challenging-arrangements": {"cases": self.cases or None},
                "bin-picking": {"objects": self.objects}}.get(self.name, {})
