"""Trials in parallel Ray workers, each with its own simulator; ``ray_address`` joins an existing cluster.

Each trial is seeded by its index in the plan, never by the worker that runs it, so the records (and the
metrics) are those of a one-process run whatever the number of workers; they come back in plan order.
Ray is an optional extra: ``pip install 'romannet[ray]'``.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from romannet.envs.config import EnvConfig
from romannet.errors import RomannetError
from romannet.evaluation.metrics import TrialRecord, write_trials
from romannet.sim.config import WorkbenchConfig
from romannet.tasks.config import TaskConfig

_CONNECT_TIMEOUT_S = 5.0


def require_ray(workers: int) -> Any:
    """The ray module, or a one-line error saying how to install it."""
    try:
        import ray
    except ImportError:
        raise RomannetError(f"--workers {workers} needs Ray: pip install 'romannet[ray]'") from None
    return ray


def check_reachable(address: str) -> None:
    """Refuse, in one line and at once, a Ray address (host:port) that nothing answers at."""
    host, _, port = address.rpartition(":")
    if not host or not port.isdigit():
        raise RomannetError(f"Ray address '{address}' is not of the form host:port")
    try:
        socket.create_connection((host, int(port)), timeout=_CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        raise RomannetError(f"cannot reach the Ray cluster at {address}: {exc}") from None


class _Worker:
    """One simulator and one policy in a Ray worker process."""

    def __init__(self, task: TaskConfig, sim: WorkbenchConfig, env: EnvConfig, policy: str) -> None:
        import torch

        from romannet.evaluation.factory import make_env, make_policy, policy_label

        torch.set_num_threads(1)  # one core per worker
        self.env = make_env(task, sim, env)
        self.policy = make_policy(policy, self.env)
        self.label = policy_label(policy)

    def run(self, index: int, case: str | None, run: int, seed: int) -> tuple[int, dict[str, Any]]:
        from romannet.evaluation.harness import run_trial

        return index, run_trial(self.env, self.policy, case, run, seed, self.label).to_json()


def evaluate_parallel(
    task: TaskConfig,
    sim: WorkbenchConfig,
    env: EnvConfig,
    policy: str,
    plan: Iterable[tuple[str | None, int, int]],
    workers: int,
    ray_address: str | None = None,
    trials_path: Path | None = None,
    on_trial: Callable[[TrialRecord], None] | None = None,
) -> list[TrialRecord]:
    """Run ``plan`` on ``workers`` Ray workers; records are appended to ``trials_path`` as trials end."""
    ray = require_ray(workers)
    if ray_address is not None:
        check_reachable(ray_address)
    started_here = not ray.is_initialized()
    if started_here:
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no usage report over the network
        ray.init(address=ray_address, num_cpus=None if ray_address else workers, include_dashboard=False,
                 log_to_driver=False, configure_logging=False)
    try:
        from ray.util import ActorPool

        actor = ray.remote(num_cpus=1)(_Worker)
        pool = ActorPool([actor.remote(task, sim, env, policy) for _ in range(workers)])
        items = list(enumerate(plan))
        results: dict[int, TrialRecord] = {}
        for index, data in pool.map_unordered(lambda a, item: a.run.remote(item[0], *item[1]), items):
            record = TrialRecord.from_json(data)
            results[index] = record
            if trials_path is not None:
                write_trials(trials_path, [record])
            if on_trial is not None:
                on_trial(record)
        return [results[index] for index in sorted(results)]
    finally:
        if started_here:
            ray.shutdown()
