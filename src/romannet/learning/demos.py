"""Demonstrations: the oracle's episodes of a task, recorded once, read back lazily episode by episode.

On disk (``romannet demos --out DIR``), format ``romannet-demos/2``:

    DIR/
        index.json                  what the folder holds (written atomically after every episode)
        episode-000000.safetensors  one kept episode of T steps, the arrays (safetensors, no pickle):
            color    (T, H, W, 3) uint8    the colour map each action was chosen from
            height   (T, H, W) float32     its height map, metres above the table
            actions  (T, 4) int64          the executed actions, as the environment takes them (see below)
            rewards  (T,) float32          the increment of the episode's total that each step brought
        episode-000001.safetensors  ...

An action is (primitive, rotation, row, column), as every task's environment takes it (MultiDiscrete
[3, R, H, W]): primitive indexes ("push", "pick", "place"), the gripper's yaw is theta = rotation * 2 pi / R, and
a pick and its place are two steps (the paper's tasks and the Ravens tasks alike).

``index.json`` holds ``format``; ``task``; ``task_revision`` (the task's ``Task.revision`` when recorded; a folder
without it counts as revision 1); ``split`` ("train": seeds 0, 2, 4, ...; "test": 1, 3, 5, ..., the
Ravens protocol; each episode is reset with ``options={"mode": split}``, which the Ravens tasks read);
``keep_above`` (0.99); ``map_shape`` [H, W]; ``rotations`` R; ``config`` (the resolved configuration sections
that shape the episodes: everything but the learners' sections); ``episodes``, the kept ones in order, each
``{"file", "seed", "steps", "total", "primitives", "bytes", "sha256"}`` (``primitives``: the name of each step's
primitive); and ``rejected``, the seeds tried whose episode was not kept, each ``{"seed", "steps", "total"}``.

An episode is kept only when its total reward exceeds ``keep_above``. The total is the environment's
``info["total_reward"]`` (the Ravens tasks' partial credit, 0 to 1); a task without one (the paper's own tasks)
is scored by its task progress ``info["progress"]`` (P, which is 1 exactly when the goal is reached), so there
too only completed episodes are kept. The seeds are tried in order, rejected ones included, so ``N`` episodes
are those of the first seeds of the split on which the oracle succeeds, whatever N.

``record_demos_parallel`` (``romannet demos --workers N``) runs the episodes in N Ray workers, each with its own
simulator: the seeds are handed out in order and the driver adds the episodes in seed order, so the folder is
that of a one-process recording, byte for byte (episodes the workers finished beyond the last one needed are
dropped).

Recording again into the same folder continues after the last seed tried (an interrupted recording loses at most
the episodes in progress); a folder of another task, task revision, split or configuration is refused (training
from one of another revision too), and so is one of another format (e.g. ``romannet-demos/1``, whose index also
named an action layout), with the advice to record it again.
Reading checks each episode's size and sha256 against the index when it is loaded: a missing, truncated or
corrupt file is reported in one line, never skipped.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from itertools import count, pairwise
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import safetensors.numpy

from romannet.distributed import ordered_map, ray_session
from romannet.envs.policies import Policy
from romannet.errors import RomannetError
from romannet.files import file_sha256, one_line, replace_atomically
from romannet.sim import PRIMITIVES
from romannet.typed_config import first_difference

FORMAT = "romannet-demos/2"
INDEX = "index.json"
SPLITS = ("train", "test")
#: Episodes are kept only when their total reward exceeds this (the Ravens protocol).
KEEP_ABOVE = 0.99
#: The sections of a run's configuration that do not shape the episodes (those of the learners).
LEARNER_SECTIONS = ("preset", "learner", "model", "learning", "imitation", "transporter")
#: Recording gives up after this many rejected episodes in a row: the oracle is not solving the task.
MAX_REJECTED_IN_A_ROW = 20
ARRAYS = {"color": np.uint8, "height": np.float32, "actions": np.int64, "rewards": np.float32}
#: The length of an action: (primitive, rotation, row, column).
ACTION_LENGTH = 4


@dataclass(frozen=True)
class Episode:
    """One demonstration of T steps (the arrays as in the module docstring)."""

    seed: int
    total: float
    color: np.ndarray  # (T, H, W, 3) uint8
    height: np.ndarray  # (T, H, W) float32 metres
    actions: np.ndarray  # (T, 4) int64
    rewards: np.ndarray  # (T,) float32


def split_seed(split: str, k: int) -> int:
    """The k-th seed of a split: training seeds are even (0, 2, 4, ...), test seeds odd (1, 3, 5, ...)."""
    if split not in SPLITS:
        raise RomannetError(f"unknown split '{split}' (expected one of {', '.join(SPLITS)})")
    return 2 * k + (split == "test")


def action_rotations(action_space: Any) -> int:
    """R of an environment's MultiDiscrete [3, R, H, W] actions; any other action space is refused."""
    nvec = [int(v) for v in getattr(action_space, "nvec", ())]
    if len(nvec) != ACTION_LENGTH or nvec[0] != len(PRIMITIVES):
        space = " ".join(str(action_space).split())
        raise RomannetError(f"the environment's action space {space} is not MultiDiscrete [3, R, H, W] "
                            "(primitive, rotation, row, column)")
    return nvec[1]


def total_reward(info: Mapping[str, Any]) -> float:
    """The episode's total reward so far: ``total_reward`` where the task gives one, else its progress P."""
    if "total_reward" in info:
        return float(info["total_reward"])
    return float(info.get("progress", 0.0))


def episode_config(config: Mapping[str, Any]) -> dict[str, Any]:
    """The sections of a resolved configuration (as a dict) that shape the episodes."""
    return {key: value for key, value in config.items() if key not in LEARNER_SECTIONS}


@dataclass(frozen=True)
class Transition:
    """One step of an episode: the observation and info its action was chosen from, the action (primitive,
    rotation, row, column) and the observation and info the environment answered with."""

    observation: dict[str, np.ndarray]
    info: dict[str, Any]
    action: np.ndarray  # (4,) int64
    next_observation: dict[str, np.ndarray]
    next_info: dict[str, Any]


def play(env: gym.Env, policy: Policy, seed: int, split: str) -> Iterator[Transition]:
    """The steps of one episode of ``policy`` from ``env.reset(seed=seed)`` (in the split's mode) to its end
    (terminated or truncated), one at a time."""
    observation, info = env.reset(seed=seed, options={"mode": split})
    policy.reset(seed)
    terminated = truncated = False
    while not (terminated or truncated):
        action = np.asarray(policy.act(observation, info), dtype=np.int64).reshape(-1)
        next_observation, _, terminated, truncated, next_info = env.step(action)
        yield Transition(observation, info, action, next_observation, next_info)
        observation, info = next_observation, next_info


def run_episode(env: gym.Env, policy: Policy, seed: int, split: str) -> Episode:
    """One episode of ``policy`` (see :func:`play`), as a demonstration keeps it."""
    transitions = list(play(env, policy, seed, split))
    totals = [total_reward(transitions[0].info)] + [total_reward(step.next_info) for step in transitions]
    steps = {"color": [step.observation["color"] for step in transitions],
             "height": [step.observation["height"] for step in transitions],
             "actions": [step.action for step in transitions],
             "rewards": [after - before for before, after in pairwise(totals)]}
    arrays = {name: np.ascontiguousarray(np.stack(values), dtype=ARRAYS[name]) for name, values in steps.items()}
    return Episode(seed=seed, total=totals[-1], **arrays)


class DemoFolder:
    """A demonstrations folder: its index, read lazily episode by episode, and appended to while recording."""

    def __init__(self, folder: Path, index: dict[str, Any]) -> None:
        self.folder = Path(folder)
        self.index = index

    # -- reading ---------------------------------------------------------------------------------------------

    @classmethod
    def open(cls, folder: Path) -> DemoFolder:
        """The folder's index, checked; the episodes stay on disk until ``episode(k)`` loads one."""
        path = Path(folder) / INDEX
        if not path.is_file():
            raise RomannetError(f"{folder} holds no demonstrations ({INDEX} is missing): record them with "
                                "`romannet demos`")
        try:
            index = json.loads(path.read_bytes())
        except (OSError, ValueError) as exc:
            raise RomannetError(f"{path} cannot be read (truncated or corrupt): {one_line(exc)}") from None
        if not isinstance(index, dict):
            raise RomannetError(f"{path} is not a {FORMAT} index")
        if index.get("format") != FORMAT:  # not converted (romannet-demos/1 could hold 5-long actions): recorded anew
            raise RomannetError(f"{path} is of format {json.dumps(index.get('format'))}, not {FORMAT}: record the "
                                "demonstrations again with `romannet demos` (into another --out)")
        keys = ("task", "split", "map_shape", "rotations", "config", "episodes", "rejected")
        if any(key not in index for key in keys):
            raise RomannetError(f"{path} is not a {FORMAT} index")
        return cls(Path(folder), index)

    def __len__(self) -> int:
        return len(self.index["episodes"])

    @property
    def rotations(self) -> int:
        """R of the actions' rotation index."""
        return int(self.index["rotations"])

    def check_files(self, count: int) -> None:
        """Refuse, in one line, a first-``count`` episode whose file is missing or of the wrong size (no hashing)."""
        for entry in self.index["episodes"][:count]:
            self._check_size(entry)

    def episode(self, k: int) -> Episode:
        """Load episode ``k`` (0-based), verified against the index's size and sha256."""
        entry = self.index["episodes"][k]
        path = self._check_size(entry)
        if file_sha256(path) != entry["sha256"]:
            raise RomannetError(f"demonstration {path} is corrupt (sha256 mismatch)")
        try:
            arrays = safetensors.numpy.load_file(path)
        except Exception as exc:  # safetensors raises its own error type
            raise RomannetError(f"demonstration {path} cannot be read as safetensors: {one_line(exc)}") from None
        h, w = self.index["map_shape"]
        t = entry["steps"]
        shapes = {"color": (t, h, w, 3), "height": (t, h, w), "actions": (t, ACTION_LENGTH), "rewards": (t,)}
        for name, dtype in ARRAYS.items():
            array = arrays.get(name)
            if array is None or array.dtype != dtype or array.shape != shapes[name]:
                raise RomannetError(f"demonstration {path}: '{name}' is missing or not {np.dtype(dtype)} "
                                    f"{shapes[name]}")
        return Episode(seed=int(entry["seed"]), total=float(entry["total"]), **arrays)

    def _check_size(self, entry: Mapping[str, Any]) -> Path:
        path = self.folder / entry["file"]
        if not path.is_file():
            raise RomannetError(f"demonstration {path} is missing (listed in {self.folder / INDEX})")
        size = path.stat().st_size
        if size != entry["bytes"]:
            raise RomannetError(f"demonstration {path} is truncated or corrupt (size {size} bytes, expected "
                                f"{entry['bytes']})")
        return path

    def check_config(self, config: Mapping[str, Any], defaults: Mapping[str, Any] | None = None) -> None:
        """Refuse a run whose environment differs from the one the demonstrations were recorded in. ``defaults``
        (a configuration of default values, as a dict): a key the recording lacks, added to romannet since, counts
        as recorded with its default, which is how the recording ran."""
        recorded, wanted = self.index["config"], episode_config(config)
        difference = first_difference(recorded, wanted, episode_config(defaults or {}))
        if difference is not None:
            key, was, now = difference
            raise RomannetError(f"the demonstrations in {self.folder} were recorded with {key}={json.dumps(was)}, "
                                f"this run has {json.dumps(now)}: use the same --preset, task flags and --set")

    def check_revision(self, revision: int) -> None:
        """Refuse demonstrations recorded with another revision of their task (``Task.revision``: its scene or its
        oracle changed since, so the recording shows another task); a folder from before revisions were recorded
        counts as revision 1."""
        recorded = int(self.index.get("task_revision", 1))
        if recorded != revision:
            raise RomannetError(f"the demonstrations in {self.folder} were recorded with revision {recorded} of "
                                f"'{self.index['task']}', this romannet draws revision {revision} (its scene or "
                                "oracle changed): record them again with `romannet demos` into another --out")

    # -- recording -------------------------------------------------------------------------------------------

    @classmethod
    def create_or_continue(cls, folder: Path, task: str, split: str, config: Mapping[str, Any],
                           env: gym.Env, defaults: Mapping[str, Any] | None = None, revision: int = 1) -> DemoFolder:
        """The folder to record into: a new one, or one of the same task, revision (``Task.revision``), split and
        configuration (``defaults``: as ``check_config``'s)."""
        if (Path(folder) / INDEX).exists():
            demos = cls.open(folder)
            if demos.index["task"] != task or demos.index["split"] != split:
                raise RomannetError(f"{folder} holds {demos.index['split']} demonstrations of "
                                    f"'{demos.index['task']}': use another --out")
            demos.check_revision(revision)
            demos.check_config(config, defaults)
            demos.check_files(len(demos))
            return demos
        split_seed(split, 0)  # refuses an unknown split before anything is written
        index = {"format": FORMAT, "task": task, "task_revision": revision, "split": split, "keep_above": KEEP_ABOVE,
                 "map_shape": [int(v) for v in env.observation_space["height"].shape],
                 "rotations": action_rotations(env.action_space),
                 "config": episode_config(config), "episodes": [], "rejected": []}
        demos = cls(Path(folder), index)
        demos.folder.mkdir(parents=True, exist_ok=True)
        demos._write_index()
        return demos

    def seeds(self) -> Iterator[int]:
        """The split's seeds, endless, from the first after every seed tried so far."""
        tried = len(self.index["episodes"]) + len(self.index["rejected"])
        return (split_seed(self.index["split"], k) for k in count(tried))

    def add(self, episode: Episode) -> bool:
        """Keep ``episode`` (total above ``keep_above``) as the next file, or note its seed as rejected."""
        entry: dict[str, Any] = {"seed": episode.seed, "steps": len(episode.actions), "total": episode.total}
        if episode.total <= KEEP_ABOVE:
            self.index["rejected"].append(entry)
            self._write_index()
            return False
        path = self.folder / f"episode-{len(self):06d}.safetensors"
        arrays = {name: getattr(episode, name) for name in ARRAYS}
        replace_atomically(path, lambda tmp: safetensors.numpy.save_file(arrays, tmp, metadata={"format": FORMAT}))
        entry.update(file=path.name, primitives=[PRIMITIVES[int(p)] for p in episode.actions[:, 0]],
                     bytes=path.stat().st_size, sha256=file_sha256(path))
        self.index["episodes"].append(entry)
        self._write_index()
        return True

    def _write_index(self) -> None:
        data = (json.dumps(self.index, indent=1) + "\n").encode("utf-8")
        replace_atomically(self.folder / INDEX, lambda tmp: tmp.write_bytes(data))


def record_demos(env: gym.Env, oracle: Policy, demos: DemoFolder, episodes: int,
                 on_episode: Callable[[Episode, bool], None] | None = None) -> None:
    """Record oracle episodes into ``demos`` until it keeps ``episodes`` of them."""
    split = demos.index["split"]
    _add_until(demos, (run_episode(env, oracle, seed, split) for seed in demos.seeds()), episodes, on_episode)


class _Recorder:
    """One simulator and its oracle in a Ray worker process."""

    def __init__(self, make_env: Callable[[], gym.Env], make_oracle: Callable[[gym.Env], Policy]) -> None:
        import torch

        torch.set_num_threads(1)  # one core per worker
        self.env = make_env()
        self.oracle = make_oracle(self.env)

    def run(self, seed: int, split: str) -> Episode:
        return run_episode(self.env, self.oracle, seed, split)


def record_demos_parallel(make_env: Callable[[], gym.Env], make_oracle: Callable[[gym.Env], Policy],
                          demos: DemoFolder, episodes: int, workers: int, ray_address: str | None = None,
                          on_episode: Callable[[Episode, bool], None] | None = None) -> None:
    """``record_demos`` in ``workers`` Ray workers, each with the environment of ``make_env()`` and the oracle of
    ``make_oracle(env)`` (both picklable); ``ray_address`` joins an existing cluster. The folder is the one
    ``record_demos`` writes."""
    if len(demos) >= episodes:
        return  # nothing to record: no cluster to start
    split = demos.index["split"]
    with ray_session(workers, ray_address) as ray:
        recorder = ray.remote(num_cpus=1)(_Recorder)
        actors = [recorder.remote(make_env, make_oracle) for _ in range(workers)]
        _add_until(demos, ordered_map(actors, lambda a, seed: a.run.remote(seed, split), demos.seeds()), episodes,
                   on_episode)


def _add_until(demos: DemoFolder, candidates: Iterable[Episode], episodes: int,
               on_episode: Callable[[Episode, bool], None] | None) -> None:
    """Add ``candidates`` (the episodes of the folder's next seeds, in order, endless) to ``demos`` until it keeps
    ``episodes`` of them; no candidate is drawn beyond the last one needed."""
    pending = iter(candidates)
    rejected_in_a_row = 0
    while len(demos) < episodes:
        episode = next(pending)
        kept = demos.add(episode)
        rejected_in_a_row = 0 if kept else rejected_in_a_row + 1
        if on_episode is not None:
            on_episode(episode, kept)
        if rejected_in_a_row >= MAX_REJECTED_IN_A_ROW:
            raise RomannetError(f"the oracle's last {rejected_in_a_row} episodes (up to seed {episode.seed}) all "
                                f"ended with a total of at most {KEEP_ABOVE}: is the task's oracle solving it?")
