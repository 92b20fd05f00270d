"""Distributed experience collection, Ape-X style: N Ray actors act, one learner learns (``romannet train --actors N``).

What flows where:

* learner -> actors: every ``publish_every`` learning steps (and once at the start) the learner puts its weights
  and its exploration state (LAE's epsilon and loss window, or the decaying epsilon's step count), both driven by
  its own losses, into Ray's object store; every request to an actor carries the latest publication, which the
  actor loads when it is new to it.
* actors -> learner: each actor runs its own environment and acts exactly as the one-process `Trainer` does
  (decide with the allowed networks, all rotations in one batch, fed the previous action's Q map; eq. 9 over the
  top k of each network with the published epsilon; the reward of eq. 3). Once a transition's next state is
  decided on, its greedy Q (0 across the end of a trial) is what eq. 2 bootstraps with, and the actor hands on
  the transition: the colour and height maps and previous-action Q input it decided on, the action, X, P, the
  reward, the prediction at the executed pixel, that next max Q, and the action's log row. Each actor has one
  request in flight, so it acts on while the learner learns.
* the learner takes the transitions as they come, one per iteration, and learns on each as the Trainer's step 2
  does: the eq. 2 label, one SGD step on the TPG-labelled region, the exploration update from the loss, and one
  transition drawn from its rank-based prioritized replay. Iterations, the log, checkpoints (weights, optimiser,
  replay, exploration, each actor's next trial), the progress bar and Ctrl-C are those of ``romannet train``.

How this differs from the one-process run:

* eq. 2's bootstrap Q comes from the actor's copy of the weights, up to ``publish_every`` learning steps (and the
  transitions in flight) older than the learner's; the actors' epsilon lags by as much.
* a log row's label and loss are those of its own action (in the one-process log, of the previous action); every
  row names its actor (``"actor"``), and ``"trial"`` counts that actor's trials.
* actor a's trial t has the scene of seed ``ACTOR_SEED_BASE + (seed * MAX_ACTORS + a) * 1_000_003 + t``, apart
  from the one-process run's training seeds and from the evaluation's.
* ``--resume`` continues from the last checkpoint's weights, optimiser, replay and exploration, with each actor
  starting a new trial after the last one it had handed in: the trials in progress, the transitions in flight and
  the order of arrival are not restored, so a resumed run is not the exact continuation of an uninterrupted one.

Devices: the learner's networks run on the run's device; each actor resolves the device it is handed in its own
process (``romannet.devices.worker_device``: with CUDA, a share of the cluster's GPUs, so that N actors on one GPU
share it) and names the one it uses (``ActorLearner``'s ``on_actors`` hears them). The weights travel from the
host.

A crashed actor (its process died, or its step raised) is replaced by a new one starting at that actor's next
trial; the run goes on, and the log row of the next iteration says so under ``"events"``. An actor that fails
before handing in any transition is taken for a failure that would recur, and stops the run with its error.
"""

from __future__ import annotations

import dataclasses
import logging
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from romannet.devices import describe, resolve_device, worker_device
from romannet.distributed import ray_session
from romannet.envs.manipulation import ManipulationEnv
from romannet.errors import RomannetError
from romannet.learning.agent import Agent, Pending, Rollout, build_model, make_exploration
from romannet.learning.config import MAX_ACTORS, LearningConfig, ModelConfig
from romannet.learning.trainer import Trainer

logger = logging.getLogger(__name__)

#: Above every one-process training seed (``TRAINING_SEED_BASE + seed * 1_000_003 + trial``, below this for seeds
#: under 998,000) and every evaluation seed (0, 1, 2, ...).
ACTOR_SEED_BASE = 10**12


def actor_trial_seed(seed: int, actor: int, trial: int) -> int:
    """The scene of actor ``actor``'s trial ``trial`` in a run of ``seed`` (distinct for trials under 1,000,003)."""
    return ACTOR_SEED_BASE + (seed * MAX_ACTORS + actor) * 1_000_003 + trial


@dataclass
class Transition:
    """One transition an actor hands to the learner, ready for its eq. 2 label."""

    actor: int
    pending: Pending  # the maps, previous-action Q input, action, reward, X and prediction (the actor's iteration)
    next_max_q: float  # s_{t+1}'s greedy Q by the actor's weights; 0 across the end of a trial
    row: dict[str, Any]  # the action's log row


class ExperienceActor:
    """One environment in a Ray actor process, acting with the learner's last published weights and exploration:
    the Trainer's rollout, with a step 2 that hands each transition to the learner."""

    def __init__(self, make_env: Callable[[], ManipulationEnv], model: ModelConfig, learning: LearningConfig,
                 index: int, first_trial: int, device: str = "auto") -> None:
        torch.set_num_threads(1)  # one core per actor
        self.device = resolve_device(device)
        self.env, self.learning, self.index = make_env(), learning, index
        self.model = build_model(model, self.env, self.device)
        self.exploration = make_exploration(learning)
        rng = np.random.default_rng([learning.seed, 2, index, first_trial])  # a replacement draws anew
        self.agent = Agent(self.model, learning, self.hand_on, self.exploration, rng,
                           self.env.action_grid.grid.resolution, training=True)
        self.rollout = Rollout(self.env, self.agent, self.trial_seed)
        self.rollout.trial = first_trial
        self.iteration = 0  # the actor's own count of actions
        self.version = -1  # the publication the weights are from
        self._completed: list[tuple[Pending, float]] = []
        self._rows: dict[int, dict[str, Any]] = {}

    def trial_seed(self, trial: int) -> int:
        return actor_trial_seed(self.learning.seed, self.index, trial)

    def device_name(self) -> str:
        """The device this actor's networks run on, as records name it."""
        return describe(self.device)

    def hand_on(self, pending: Pending, next_max_q: float) -> None:
        """Step 2 of an actor: the learner learns on the transition."""
        self._completed.append((pending, next_max_q))

    def collect(self, version: int, weights: list[Any], exploration: dict[str, Any]) -> list[Transition]:
        """Act until at least one transition is complete, with publication ``version``: ``weights`` holds the
        ObjectRef of its state_dict (fetched only when the version is new here), ``exploration`` its state."""
        if version != self.version:
            import ray

            self.model.load_state_dict(ray.get(weights[0]))
            self.version = version
        self.exploration.load_state_dict(exploration)
        self.rollout.prepare()
        while not self._completed:
            row = self.rollout.step(self.iteration)
            self.iteration += 1
            self._rows[row["iteration"]] = row
        completed, self._completed = self._completed, []
        return [Transition(self.index, pending, next_max_q, self._rows.pop(pending.iteration))
                for pending, next_max_q in completed]


def failure(exc: Exception) -> str:
    """What an actor's failure says, on one line: the type and first line of what it raised."""
    cause = getattr(exc, "cause", None) or exc  # a RayTaskError wraps what the actor raised
    lines = str(cause).strip().splitlines()
    return f"{type(cause).__name__}: {lines[0] if lines else ''}"


class ActorFleet:
    """``count`` Ray actors, each with one request in flight; one that crashes is replaced and reported."""

    def __init__(self, ray: Any, spawn: Callable[[int, int], Any], count: int, next_trials: dict[int, int]) -> None:
        self.ray = ray
        self._spawn = spawn  # (actor index, first trial) -> a new actor's handle
        #: Each actor's next trial: one after the last it handed a transition of.
        self.next_trials = {index: next_trials.get(index, 0) for index in range(count)}
        self.actors: dict[int, Any] = {}
        self._delivered: dict[int, bool] = {}
        self._in_flight: dict[Any, int] = {}  # request -> actor index
        self._ready: deque[Transition] = deque()
        self._events: list[str] = []
        self._publication: tuple[int, list[Any], dict[str, Any]] | None = None

    def publish(self, weights: dict[str, torch.Tensor], exploration: dict[str, Any]) -> None:
        """Make ``weights`` and ``exploration`` the ones the next requests carry."""
        version = 0 if self._publication is None else self._publication[0] + 1
        self._publication = (version, [self.ray.put(weights)], exploration)

    def start(self) -> None:
        """Start every actor (after the first publication)."""
        for index in self.next_trials:
            self._start(index)

    def next(self) -> Transition:
        """The next transition any actor hands in (waiting for one); crashed actors are replaced meanwhile."""
        while not self._ready:
            (request,), _ = self.ray.wait(list(self._in_flight), num_returns=1)
            index = self._in_flight.pop(request)
            try:
                batch = self.ray.get(request)
            except (self.ray.exceptions.RayActorError, self.ray.exceptions.RayTaskError) as exc:
                self._replace(index, exc)
                continue
            self._delivered[index] = True
            self._request(index)
            for transition in batch:
                self.next_trials[index] = max(self.next_trials[index], transition.row["trial"] + 1)
            self._ready.extend(batch)
        return self._ready.popleft()

    def devices(self) -> list[str]:
        """The device each actor's networks run on, in the actors' order (waiting for them to start)."""
        try:
            return self.ray.get([self.actors[index].device_name.remote() for index in sorted(self.actors)])
        except (self.ray.exceptions.RayActorError, self.ray.exceptions.RayTaskError) as exc:
            raise RomannetError(f"an actor failed to start: {failure(exc)}") from None

    def take_events(self) -> list[str]:
        """What happened to the actors since the last call (restarts), one line each."""
        events, self._events = self._events, []
        return events

    def stop(self) -> None:
        """End every actor's process."""
        for actor in self.actors.values():
            self.ray.kill(actor)
        self._in_flight.clear()

    def _start(self, index: int) -> None:
        self.actors[index] = self._spawn(index, self.next_trials[index])
        self._delivered[index] = False
        self._request(index)

    def _request(self, index: int) -> None:
        assert self._publication is not None, "publish before starting the actors"
        version, weights, exploration = self._publication
        self._in_flight[self.actors[index].collect.remote(version, weights, exploration)] = index

    def _replace(self, index: int, exc: Exception) -> None:
        reason = failure(exc)
        if not self._delivered[index]:
            raise RomannetError(f"actor {index} failed before handing in any experience: {reason}")
        self.ray.kill(self.actors[index])
        event = f"actor {index} crashed ({reason}); replaced by a new one from its trial {self.next_trials[index]}"
        logger.warning(event)
        self._events.append(event)
        self._start(index)


class ActorLearner(Trainer):
    """The learner of an Ape-X run: learns on what ``learning.actors`` Ray actors stream to it, writing into
    ``run_dir`` as the Trainer does. ``env`` gives the learner its shapes (the networks, the label maps) and is
    not stepped; ``make_env`` builds each actor's; ``ray_address`` joins a cluster instead of starting one;
    ``device`` is the learner's and what the actors ask for (see the module's docstring), ``on_actors`` hears
    the devices the actors use (each actor's, in order) once they have started."""

    def __init__(self, env: ManipulationEnv, make_env: Callable[[], ManipulationEnv], model: ModelConfig,
                 learning: LearningConfig, run_dir: Path, ray_address: str | None = None,
                 device: str | torch.device = "auto", on_actors: Callable[[list[str]], None] | None = None) -> None:
        super().__init__(env, model, learning, run_dir, device)
        self.make_env, self.model_config, self.ray_address = make_env, model, ray_address
        self.asked_device, self.on_actors = str(device), on_actors
        self.actor_trials: dict[int, int] = {}
        self.fleet: ActorFleet | None = None

    def run(self, iterations: int, on_iteration: Callable[[dict[str, Any]], None] | None = None,
            time_limit_s: float | None = None) -> None:
        """Train until ``iterations`` in total on the actors' experience (checkpoints, Ctrl-C and ``time_limit_s``
        as ``IterativeRun.run``)."""
        count = self.learning.actors
        with ray_session(count, self.ray_address, flag="--actors") as ray:
            device, gpus = worker_device(self.asked_device, ray.cluster_resources().get("GPU", 0), count)
            actor = ray.remote(num_cpus=1, num_gpus=gpus)(ExperienceActor)
            self.fleet = ActorFleet(
                ray, lambda index, trial: actor.remote(self.make_env, self.model_config, self.learning, index, trial,
                                                       device),
                count, self.actor_trials)
            self.publish()
            self.fleet.start()
            if self.on_actors is not None:
                self.on_actors(self.fleet.devices())
            try:
                super().run(iterations, on_iteration, time_limit_s)
            finally:
                self.actor_trials = self.fleet.next_trials
                self.fleet.stop()
                self.fleet = None

    def prepare(self) -> None:
        """Nothing to set up: the actors run the trials."""

    def step(self) -> dict[str, Any]:
        """One iteration: the next transition from the actors, learned on as the Trainer's step 2 (eq. 2 label
        from the actor's next max Q, SGD, exploration update, one prioritized replay). Returns its log row."""
        assert self.fleet is not None, "step runs inside run()"
        transition = self.fleet.next()
        pending = transition.pending  # its maps arrive as read-only views of Ray's object store: copied
        pending = dataclasses.replace(pending, iteration=self.iteration, color=pending.color.copy(),
                                      height=pending.height.copy(), prev_q=pending.prev_q.copy())
        learned = self.learn(pending, transition.next_max_q)
        row = {**transition.row, "iteration": self.iteration, "actor": transition.actor,
               "label": learned["label"], "loss": learned["loss"]}
        events = self.fleet.take_events()
        if events:
            row["events"] = events
        self.recent[row["primitive"]].append(row["X"])
        self.iteration += 1
        if self.iteration % self.learning.publish_every == 0:
            self.publish()
        return row

    def publish(self) -> None:
        """Send the current weights (from the host) and exploration state to the actors' next requests."""
        assert self.fleet is not None, "publish runs inside run()"
        weights = {key: value.detach().cpu() for key, value in self.model.state_dict().items()}
        self.fleet.publish(weights, self.exploration.state_dict())

    def checkpoint_contents(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        arrays, state = super().checkpoint_contents()
        trials = self.fleet.next_trials if self.fleet is not None else self.actor_trials
        state["actor_trials"] = {str(index): trial for index, trial in trials.items()}
        return arrays, state

    def resume(self) -> None:
        """Continue from the latest checkpoint: its weights, optimiser, replay and exploration, and each actor's next
        trial (not an exact continuation, see the module's docstring)."""
        checkpoint = self.restore_learning()
        trials = checkpoint.state.get("actor_trials", {})  # none in a one-process run's checkpoint
        self.actor_trials = {int(index): int(trial) for index, trial in trials.items()}
