"""The Ravens decision diagnostic (benchmarks/diagnostics/ravens_decisions.py): replayed trials' picks and places
against the objects the oracle would have picked."""

import dataclasses
from typing import Any

import pytest

from benchmarks.diagnostics.ravens_decisions import replay_decisions
from romannet.envs.manipulation import ManipulationEnv
from romannet.envs.policies import OraclePolicy
from romannet.evaluation.harness import run_trial
from romannet.sim.actions import PixelAction, WorldAction
from romannet.tasks.ravens.base import planar_pose

SEED = 4


class ScriptedPolicy:
    """A policy of these tests: greedy, no state between trials; ``act`` is each one's own."""

    explored = False

    def __init__(self, env: ManipulationEnv) -> None:
        self.env = env

    def reset(self, seed: int) -> None:
        """No state between trials."""


class DistractorPolicy(ScriptedPolicy):
    """Picks a block no goal wants (a distractor) and puts it down at the workspace's centre, then repeats."""

    def act(self, observation: dict[str, Any], info: dict[str, Any]) -> PixelAction:
        env, grid = self.env, self.env.action_grid
        if env.bench.held_object() is None:
            wanted = {obj.body for goal in env.task.goals for obj in goal.objects}
            block = next(obj for obj in env.bench.scene.objects if obj.body not in wanted)
            pose = planar_pose(env.bench, block)
            return grid.nearest(grid.snap(WorldAction("pick", pose.x, pose.y, 0.0)))
        centre = env.bench.config.workspace.center
        return grid.nearest(grid.snap(WorldAction("place", centre[0], centre[1], 0.0)))


@pytest.fixture(scope="module")
def env():
    env = ManipulationEnv("place-red-in-green", preset="ravens-cpu")
    yield env
    env.close()


def test_the_oracles_picks_take_its_objects_and_its_places_raise_the_reward(env):
    trial = run_trial(env, OraclePolicy(env), None, 0, SEED, "oracle")
    counts = replay_decisions(env, [trial], "train")
    picks = sum(a.action.primitive == "pick" for a in trial.actions)
    assert trial.done and counts["diverged"] == 0 and counts["mean_reward"] == 1.0
    assert counts["picks"] == {"failed": 0, "oracle_object": picks, "other_object": 0}
    assert counts["places"] == {"raised": picks, "at_target": 0, "missed": 0, "other_object": 0}


def test_a_distractors_picks_and_places_count_as_other_objects(env):
    policy = DistractorPolicy(env)
    trial = run_trial(env, policy, None, 0, SEED, "distractor")
    counts = replay_decisions(env, [dataclasses.replace(trial, actions=trial.actions[:4])], "train")
    assert counts["diverged"] == 0
    assert counts["picks"]["other_object"] == 2 and counts["places"]["other_object"] == 2


def test_a_replay_that_departs_from_its_record_counts_as_diverged(env):
    trial = run_trial(env, OraclePolicy(env), None, 0, SEED, "oracle")
    first = dataclasses.replace(trial.actions[0], success=not trial.actions[0].success)
    counts = replay_decisions(env, [dataclasses.replace(trial, actions=[first, *trial.actions[1:]])], "train")
    assert counts["diverged"] == 1 and sum(counts["picks"].values()) == 0


class BesideTheBlockPolicy(ScriptedPolicy):
    """Picks on the table 5 cm from a red block's centre, every time: the pick holds nothing and the state stays."""

    def act(self, observation: dict[str, Any], info: dict[str, Any]) -> PixelAction:
        block = self.env.task.goals[0].objects[0]
        pose = planar_pose(self.env.bench, block)
        grid = self.env.action_grid
        return grid.nearest(grid.snap(WorldAction("pick", pose.x + 0.05, pose.y, 0.0)))


def test_failed_picks_count_their_distance_from_the_oracles_cells_and_their_repeats(env):
    trial = run_trial(env, BesideTheBlockPolicy(env), None, 0, SEED, "beside")
    failed = dataclasses.replace(trial, actions=[a for a in trial.actions if not a.success][:3])
    assert len(failed.actions) == 3 and all(a.action.primitive == "pick" for a in failed.actions)
    counts = replay_decisions(env, [failed], "train")
    assert counts["diverged"] == 0 and counts["picks"]["failed"] == 3
    assert counts["repeated_failed_picks"] == 2, "the same point twice more"
    red = env.task.goals[0].objects[0].shape.name
    assert counts["failed_picks_nearest_shape"] == {red: 1}, "the first of the three, beside the red block"
    low, *quartiles = counts["failed_pick_mm_from_oracle_cells_min_and_quartiles"]
    assert 20 < low < 50 and quartiles == [low] * 3, "5 cm from the block's centre, a 4 cm block: 3 cm off its top"
    centre_low, *centre_quartiles = counts["failed_pick_mm_from_oracle_objects_min_and_quartiles"]
    assert 45 < centre_low < 55 and centre_quartiles == [centre_low] * 3, "5 cm, snapped to the action grid"


class SlotPolicy(ScriptedPolicy):
    """Picks a kit's first shape where the oracle may and puts it down ``shift_m`` (m, along x) beside a slot of its
    kind, or of another kind (``other_kind``), every time."""

    def __init__(self, env: ManipulationEnv, other_kind: bool, shift_m: float) -> None:
        super().__init__(env)
        self.other_kind, self.shift_m = other_kind, shift_m

    def act(self, observation: dict[str, Any], info: dict[str, Any]) -> PixelAction:
        env, grid = self.env, self.env.action_grid
        task, bench = env.task, env.bench
        goal = task.goals[0]
        shape = planar_pose(bench, goal.objects[0])
        if bench.held_object() is None:
            i, j = task.pick_cells(bench, goal.objects[0])[0]
            x, y = (float(v) for v in bench.grid.cell_center(i, j))
            self.offset = (x - shape.x, y - shape.y)
            return grid.nearest(grid.snap(WorldAction("pick", x, y, 0.0)))
        slot = next(t for k, t in enumerate(goal.targets) if goal.allowed[0][k] != self.other_kind)
        return grid.nearest(grid.snap(WorldAction("place", slot.x + self.shift_m + self.offset[0],
                                                  slot.y + self.offset[1], 0.0)))


def _kit_seed_with_two_kinds(env: ManipulationEnv) -> int:
    """A seed whose kit's first shape has a slot of another kind beside its own."""
    for seed in range(SEED, SEED + 20):
        env.reset(seed=seed)
        if not env.task.goals[0].allowed[0].all():
            return seed
    raise AssertionError("no kit of two kinds in 20 seeds")


@pytest.mark.parametrize(("other_kind", "shift_m", "where"), [(True, 0.0, "at_other_target"),
                                                             (False, 0.015, "near_allowed_target")])
def test_a_missed_place_counts_where_it_left_the_shape(other_kind, shift_m, where):
    kits = ManipulationEnv("assembling-kits", preset="ravens-cpu")
    try:
        seed = _kit_seed_with_two_kinds(kits)
        trial = run_trial(kits, SlotPolicy(kits, other_kind, shift_m), None, 0, seed, "slot")
        counts = replay_decisions(kits, [dataclasses.replace(trial, actions=trial.actions[:2])], "train")
    finally:
        kits.close()
    assert counts["diverged"] == 0 and counts["picks"]["oracle_object"] == 1 and counts["places"]["missed"] == 1
    assert counts["missed_where"] == {**dict.fromkeys(("near_allowed_target", "at_other_target", "elsewhere"), 0),
                                      where: 1}
