"""The evaluation harness: run trials of a policy on an environment, case by case, and record every action.

Each trial is seeded by its index (``seed + index`` over all trials of the evaluation), never by anything else,
so the same seeds give the same trials in any order or process.
"""

from __future__ import annotations

import random
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from romannet.devices import resolve_device
from romannet.envs.manipulation import ManipulationEnv
from romannet.envs.policies import Policy
from romannet.evaluation.records import ActionRecord, TrialRecord, evaluation_cases, write_trials
from romannet.sim.actions import PixelAction

if TYPE_CHECKING:
    from romannet.config import RunConfig


def reset_trial(
    env: ManipulationEnv, case: str | None, seed: int, split: str = "train"
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Reset ``env`` to the start of the trial of ``case`` (see ``evaluation_cases``) and ``seed`` on the task's
    ``split``, as every trial starts: its recorded actions, replayed from here, meet the states its policy met."""
    return env.reset(seed=seed, options={"case": case, "mode": split})


def run_trial(
    env: ManipulationEnv, policy: Policy, case: str | None, run: int, seed: int, policy_name: str,
    split: str = "train",
) -> TrialRecord:
    """One trial from reset to its end (goal, cutoff or step cap); ``split`` "test" draws the task's test
    variant (assembling-kits: the shapes unseen in training)."""
    start = time.perf_counter()
    observation, info = reset_trial(env, case, seed, split)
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
        actions=actions, wall_time_s=time.perf_counter() - start, split=split,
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


#: Seed of the first trial of every periodic evaluation during training (``romannet train --eval-every``): apart
#: from training's scenes (from learning/trainer.py's 1_000_000_000 up) and from the tables' seeds 0, 1, ...
PERIODIC_SEED_BASE = 2_000_000_000
#: What each periodic evaluation records (keys of ``summarise``'s table).
PERIODIC_METRICS = ("completion_rate", "pick_success_rate", "action_efficiency")


class PeriodicEvaluation:
    """The greedy policy of a training run's current weights on the same ``runs`` trials (per case) each time it is
    called, in an environment of its own: seeds from PERIODIC_SEED_BASE up, the run's learning settings, the
    networks on ``device`` (the training run's).

    Training must go on as if it never ran: the policy gets a copy of the weights, and the global random states it
    draws from (torch's, a CUDA device's, numpy's, Python's: building a model, each trial's reset) are put back
    afterwards.
    """

    def __init__(self, config: RunConfig, runs: int, device: str | torch.device = "auto") -> None:
        from romannet.evaluation.factory import make_env

        self.config, self.device = config, resolve_device(device)
        self.env = make_env(config.task, config.sim, config.env)
        cases = evaluation_cases(config.task.name, self.env.task, None)
        self.plan = trial_plan(cases, runs, PERIODIC_SEED_BASE)

    def __call__(self, weights: dict[str, torch.Tensor]) -> dict[str, float]:
        """completion_rate, pick_success_rate and action_efficiency of the greedy policy of ``weights``."""
        from romannet.evaluation.metrics import summarise
        from romannet.evaluation.policies import GreedyPolicy

        states = np.random.get_state(), random.getstate()
        cuda = [self.device.index] if self.device.type == "cuda" else []
        try:
            with torch.random.fork_rng(devices=cuda):  # torch's CPU state, and the GPU's dropout draws
                copy = {key: value.detach().clone() for key, value in weights.items()}
                policy = GreedyPolicy(self.env, self.config.model, copy, self.config.learning, self.device)
                records = evaluate(self.env, policy, "training", self.plan)
        finally:
            np.random.set_state(states[0])
            random.setstate(states[1])
        summary = summarise(records, self.env.task.name, "training", partial_credit=self.env.task.partial_credit)
        return {key: float(summary[key]) for key in PERIODIC_METRICS}

    def close(self) -> None:
        self.env.close()
