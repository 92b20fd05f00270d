"""Which task a run uses, with its options."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class TaskConfig:
    """The task and its options (only the chosen task's options are used)."""

    name: str = "block-stacking"
    #: clutter removal: blocks dropped.
    objects: int = 10
    #: block stacking: the goal stack height (2 to 5).
    goal_height: int = 4
    #: challenging arrangements: an arrangement file ("" = the 11 shipped cases).
    cases: str = ""

    def options(self) -> dict[str, object]:
        """Keyword options of the named task."""
        return {"clutter-removal": {"objects": self.objects}, "block-stacking": {"goal_height": self.goal_height},
                "challenging-arrangements": {"cases": self.cases or None}}.get(self.name, {})
