"""The evaluation harness: run trials of a policy on an environment, case by case, and record every action.

Each trial is seeded by its index (``seed + index`` over all trials of the evaluation), never by anything else,
so the same seeds give the same trials in any order or process.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from pathlib import Path

from romannet.envs.manipulation import ManipulationEnv
from romannet.envs.policies import Policy
from romannet.evaluation.records import ActionRecord, TrialRecord, write_trials
from romannet.sim.actions import PixelAction


def run_trial(
    env: ManipulationEnv, policy: Policy, case: str | None, run: int, seed: int, policy_name: str,
    split: str = "train",
) -> TrialRecord:
    """One trial from reset to its end (goal, cutoff or step cap); ``split`` "test" draws the task's test
    variant (assembling-kits: the shapes unseen in training)."""
    start = time.perf_counter()
    observation, info = env.reset(seed=seed, options={"case": case, "mode": split})
    policy.reset(seed)
    actions: list[ActionRecord] = []
    terminated = truncated = False
    while not (terminated or truncated):
        action = PixelAction.of(policy.act(observation, info))  # a policy of one's own may give the array form
        observation, _, terminated, truncated, info = env.step(action)
        x, y, theta = info["pose"]
        actions.append(
            ActionRecord(
                action=action, x=x, y=y, theta=theta,
                success=bool(info["sub_task_success"]), progress=float(info["progress"]),
                explored=bool(policy.explored),
            )
        )
    return TrialRecord(
        task=env.task.name, case=env.case, run=run, seed=seed, policy=policy_name,
        ideal_actions=max(1, env.task.ideal_actions), done=bool(terminated),
        cutoff=bool(info.get("cutoff", False)), step_cap=bool(info.get("step_cap", False)),
        actions=actions, wall_time_s=time.perf_counter() - start,
    )


def trial_plan(cases: list[str | None], runs: int, seed: int, step: int = 1) -> list[tuple[str | None, int, int]]:
    """(case, run, seed) of every trial: cases one after the other, ``runs`` each; trial k has seed + k * step
    (``seed=1, step=2``: the odd seeds, the Ravens protocol's test split)."""
    trials = ((c, r) for c in cases for r in range(runs))
    return [(case, run, seed + index * step) for index, (case, run) in enumerate(trials)]


def evaluate(
    env: ManipulationEnv,
    policy: Policy,
    policy_name: str,
    plan: Iterable[tuple[str | None, int, int]],
    trials_path: Path | None = None,
    on_trial: Callable[[TrialRecord], None] | None = None,
    split: str = "train",
) -> list[TrialRecord]:
    """Run every trial of ``plan`` on the task's ``split``; each record is appended to ``trials_path`` as soon
    as it ends."""
    records = []
    for case, run, seed in plan:
        record = run_trial(env, policy, case, run, seed, policy_name, split)
        if trials_path is not None:
            write_trials(trials_path, [record])
        if on_trial is not None:
            on_trial(record)
        records.append(record)
    return records
