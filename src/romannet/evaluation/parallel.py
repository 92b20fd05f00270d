"""Trials in parallel Ray workers, each with its own simulator; ``ray_address`` joins an existing cluster.

Each trial is seeded by its index in the plan, never by the worker that runs it, so the records (and the
metrics) are those of a one-process run whatever the number of workers; they come back, and are written, in plan
order.
Each worker resolves the device it is handed in its own process (``romannet.devices.worker_device``: with CUDA, a
share of the cluster's GPUs, so that N workers on one GPU share it) and names the one it uses.
Ray is an optional extra: ``pip install 'romannet[ray]'``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from romannet.config import RunConfig
from romannet.devices import describe, resolve_device, worker_device
from romannet.distributed import ordered_map, ray_session
from romannet.evaluation.records import TrialRecord, write_trials


class _Worker:
    """One simulator and one policy in a Ray worker process."""

    def __init__(self, config: RunConfig, policy: str, device: str, checkpoint: int | None) -> None:
        import torch

        from romannet.evaluation.factory import make_env, make_policy, policy_label

        torch.set_num_threads(1)  # one core per worker
        self.device = resolve_device(device)
        self.env = make_env(config.task, config.sim, config.env)
        self.policy = make_policy(policy, self.env, config, self.device, checkpoint)
        self.label = policy_label(policy, checkpoint)

    def device_name(self) -> str:
        """The device this worker's networks run on, as records name it."""
        return describe(self.device)

    def run(self, case: str | None, run: int, seed: int, split: str) -> dict[str, Any]:
        from romannet.evaluation.harness import run_trial

        return run_trial(self.env, self.policy, case, run, seed, self.label, split).to_json()


def evaluate_parallel(
    config: RunConfig,
    policy: str,
    plan: Iterable[tuple[str | None, int, int]],
    workers: int,
    ray_address: str | None = None,
    trials_path: Path | None = None,
    on_trial: Callable[[TrialRecord], None] | None = None,
    split: str = "train",
    device: str = "auto",
    on_workers: Callable[[list[str]], None] | None = None,
    checkpoint: int | None = None,
) -> list[TrialRecord]:
    """Run ``plan`` of ``policy`` on the task's ``split`` on ``workers`` Ray workers, each building its environment
    and policy from ``config`` (as ``make_env`` and ``make_policy`` do, a run folder's weights from its checkpoint
    of iteration ``checkpoint``, None: the latest) and asking for ``device`` (see the module's docstring);
    ``on_workers`` hears the device each worker uses once they have started. Records are
    appended to ``trials_path`` in plan order, each as soon as it and those before it have ended. An empty plan
    (a resumed evaluation with every trial kept) starts no workers."""
    plan = list(plan)
    if not plan:
        return []
    with ray_session(workers, ray_address) as ray:
        asked, gpus = worker_device(device, ray.cluster_resources().get("GPU", 0), workers)
        actor = ray.remote(num_cpus=1, num_gpus=gpus)(_Worker)
        actors = [actor.remote(config, policy, asked, checkpoint) for _ in range(workers)]
        if on_workers is not None:
            on_workers(ray.get([worker.device_name.remote() for worker in actors]))
        records = []
        for data in ordered_map(actors, lambda a, trial: a.run.remote(*trial, split), plan):
            record = TrialRecord.from_json(data)
            records.append(record)
            if trials_path is not None:
                write_trials(trials_path, [record])
            if on_trial is not None:
                on_trial(record)
        return records
