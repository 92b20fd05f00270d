"""Challenging arrangements: VPG's 11 test cases of 3-6 tightly packed blocks plus one isolated block, shipped
as an arrangement file (or any user's file); picked blocks leave the scene; done when the workspace is empty.
Push and pick. X and P as in clutter removal.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from romannet.errors import RomannetError
from romannet.sim.arrangements import ArrangementCase, find_case, load_arrangements
from romannet.sim.workbench import Workbench
from romannet.tasks.clutter_removal import ClutterRemoval


def shipped_cases_path() -> Path:
    """The package's file of the 11 challenging arrangements."""
    return Path(str(resources.files("romannet") / "data" / "challenging_arrangements.json"))


class ChallengingArrangements(ClutterRemoval):
    """Clear each case of an arrangement file; ``reset(bench, case=name)`` chooses the case."""

    name = "challenging-arrangements"

    def __init__(self, cases: Path | str | None = None) -> None:
        super().__init__(objects=1)
        self.cases: list[ArrangementCase] = load_arrangements(cases or shipped_cases_path())

    def reset(self, bench: Workbench, case: str | None = None) -> str:
        if case is None:  # training: a case at random, from the trial's seed
            chosen = self.cases[int(bench.rng.integers(len(self.cases)))]
        else:
            chosen = find_case(self.cases, case)
        bench.load_case(chosen)
        started = self._start(bench, chosen.name)
        if self.ideal_actions != len(chosen.objects):
            raise RomannetError(f"case '{chosen.name}': an object left the workspace while settling")
        return started
