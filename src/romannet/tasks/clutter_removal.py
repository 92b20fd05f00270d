"""Dense clutter removal: N blocks of the 8 shapes dropped at random; every picked block leaves the scene; done
when the workspace is empty. Push and pick.

X: the primitive succeeded (push perturbed the scene, pick raised a block). P: the fraction of the trial's
blocks picked. Blocks pushed out of the workspace leave the scene too, without counting as progress.
"""

from __future__ import annotations

import numpy as np

from romannet.sim.scene import SceneObject
from romannet.sim.workbench import Outcome, Workbench
from romannet.tasks.base import (
    Judgement,
    Snap,
    Task,
    WorldAction,
    footprint,
    grasp_candidates,
    look_ahead,
    push_candidates,
    try_action,
)


class ClutterRemoval(Task):
    """Clear a heap of random blocks (the paper trains with 10 and tests with 30)."""

    name = "clutter-removal"
    primitives = ("push", "pick")

    def __init__(self, objects: int = 10, drop_region: float = 1.0) -> None:
        """``drop_region``: the drop square's side is drawn per trial between this fraction and all of the
        workbench's full drop region's side (1: always the full region, as the paper)."""
        if objects < 1:
            raise ValueError(f"clutter removal needs at least 1 object, got {objects}")
        if not 0.0 < drop_region <= 1.0:
            raise ValueError(f"drop_region must be in (0, 1], got {drop_region}")
        self.objects = objects
        self.drop_region = drop_region
        self._initial = 0
        self._picked = 0

    def reset(self, bench: Workbench, case: str | None = None) -> str:
        bench.drop_random(self.objects, region=self._drop_square(bench))
        return self._start(bench, f"clutter-{self.objects}")

    def _drop_square(self, bench: Workbench) -> tuple[tuple[float, float], tuple[float, float]] | None:
        """A square of random side (``drop_region`` to 1 times the full region's) at a random place inside the
        full drop region; None (the full region, and no random draw) when ``drop_region`` is 1."""
        if self.drop_region == 1.0:
            return None
        low, high = (np.asarray(corner) for corner in bench.scene.drop_region)
        side = (high - low) * bench.rng.uniform(self.drop_region, 1.0)
        start = bench.rng.uniform(low, high - side)
        return (float(start[0]), float(start[1])), (float(start[0] + side[0]), float(start[1] + side[1]))

    def _start(self, bench: Workbench, case: str) -> str:
        self._discard_outside(bench)
        self._initial = len(bench.objects_in_workspace())
        self._picked = 0
        return case

    @property
    def ideal_actions(self) -> int:
        return self._initial

    def progress(self, bench: Workbench) -> float:
        return self._picked / self._initial if self._initial else 1.0

    def judge(self, bench: Workbench, outcome: Outcome) -> Judgement:
        if outcome.primitive == "pick" and outcome.success and outcome.object is not None:
            bench.remove(outcome.object)
            self._picked += 1
        self._discard_outside(bench)
        return Judgement(outcome.success, self.progress(bench), done=not bench.objects_in_workspace())

    def oracle(self, bench: Workbench, snap: Snap) -> WorldAction:
        """Pick the highest block that a looked-ahead grasp lifts; when none can be lifted, push a crowded
        block away from its nearest neighbour, choosing a push after which some block can be picked."""
        objects = bench.objects_in_workspace()
        by_height = sorted(objects, key=lambda obj: -float(bench.scene.bounds(obj)[1][2]))
        for obj in by_height:
            for action in grasp_candidates(bench, obj, snap):
                if try_action(bench, action).success:
                    return action
        pushes = [p for obj in _most_crowded_first(bench, objects) for p in push_candidates(bench, obj, objects, snap)]
        for action in pushes:
            if _push_frees_a_grasp(bench, action, snap):
                return action
        return pushes[0] if pushes else snap(WorldAction("push", 0.0, 0.0, 0.0))

    @staticmethod
    def _discard_outside(bench: Workbench) -> None:
        for obj in list(bench.scene.objects):
            if not bench.scene.in_workspace(obj) and obj is not bench.held_object():
                bench.scene.remove(obj, record=False)


def _most_crowded_first(bench: Workbench, objects: list[SceneObject]) -> list[SceneObject]:
    centres = {obj.body: footprint(bench, obj).mean(axis=0) for obj in objects}

    def nearest(obj: SceneObject) -> float:
        others = [float(np.linalg.norm(centres[obj.body] - centres[o.body])) for o in objects if o is not obj]
        return min(others, default=np.inf)

    return sorted(objects, key=nearest)


def _push_frees_a_grasp(bench: Workbench, push: WorldAction, snap: Snap) -> bool:
    """Whether ``push`` perturbs the scene and afterwards some block can be lifted (two steps of look-ahead)."""

    def frees_a_grasp(outcome: Outcome) -> bool:
        return outcome.success and any(
            try_action(bench, grasp).success
            for obj in bench.objects_in_workspace()
            for grasp in grasp_candidates(bench, obj, snap)
        )

    return look_ahead(bench, push, frees_a_grasp)
