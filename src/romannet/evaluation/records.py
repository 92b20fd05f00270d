"""Trial records of an evaluation (one JSON object per line of `trials.jsonl`), and which trials an evaluation
holds: the cases it runs and, when it resumes, the finished trials it keeps.

Records are validated on construction (types, ranges, and that a trial that reached its goal was not also
ended by the cutoff or the step cap), so a file that reads back is one the metrics can use. Reading and
writing are strict: every field is written, a missing or unknown key is refused, and a bad line is refused
with one line naming the file and the line number.
"""

from __future__ import annotations

import json
import math
import numbers
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from romannet.errors import RomannetError
from romannet.files import whole_lines, write_text_atomically
from romannet.sim import PRIMITIVES
from romannet.sim.actions import PixelAction
from romannet.typed_config import as_dict, build, first_difference, without_provenance

if TYPE_CHECKING:
    from romannet.tasks.base import Task

#: The task evaluated case by case: the cases of its arrangement file, one after the other.
ARRANGEMENTS_TASK = "challenging-arrangements"
TRIALS_NAME = "trials.jsonl"
#: What an evaluation writes into its folder, its configuration first (``--overwrite`` removes them before a fresh
#: one).
EVALUATION_FILES = ("config.json", TRIALS_NAME, "metrics.json")


# --- field checks (each returns the value as a plain Python object, so that records serialise as JSON) ---


def _show(value: Any) -> str:
    """A short repr of a bad value for an error message."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _str(name: str, value: Any) -> str:
    if not isinstance(value, str) or not value:
        raise RomannetError(f"'{name}' must be a non-empty string, got {_show(value)}")
    return value


def _int(name: str, value: Any, minimum: int | None = None) -> int:
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
        raise RomannetError(f"'{name}' must be an integer, got {_show(value)}")
    value = int(value)
    if minimum is not None and value < minimum:
        raise RomannetError(f"'{name}' must be >= {minimum}, got {value}")
    return value


def _float(name: str, value: Any, low: float | None = None, high: float | None = None) -> float:
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise RomannetError(f"'{name}' must be a number, got {_show(value)}")
    value = float(value)
    if not math.isfinite(value):
        raise RomannetError(f"'{name}' must be finite, got {value}")
    if (low is not None and value < low) or (high is not None and value > high):
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        raise RomannetError(f"'{name}' must be in [{lo}, {hi}], got {value}")
    return value


def _bool(name: str, value: Any) -> bool:
    if not isinstance(value, bool | np.bool_):
        raise RomannetError(f"'{name}' must be true or false, got {_show(value)}")
    return bool(value)


def _check_keys(data: Any, names: Iterable[str], where: str, optional: tuple[str, ...] = ()) -> None:
    """Refuse anything but a JSON object with exactly ``names`` as keys (those of ``optional`` may be absent)."""
    if not isinstance(data, Mapping):
        raise RomannetError(f"{where}: expected a JSON object, got {type(data).__name__}")
    names = list(names)
    unknown = [key for key in data if key not in names]
    if unknown:
        listed = ", ".join(_show(key) for key in unknown)
        raise RomannetError(f"{where}: unknown key{'s' if len(unknown) > 1 else ''} {listed}")
    missing = [name for name in names if name not in data and name not in optional]
    if missing:
        listed = ", ".join(f"'{name}'" for name in missing)
        raise RomannetError(f"{where}: missing key{'s' if len(missing) > 1 else ''} {listed}")


# --- records ---


@dataclass(frozen=True)
class ActionRecord:
    """One executed action of a trial.

    action: the pixel action (primitive "push", "pick" or "place", the index of the chosen rotation and the map
    cell, row i and column j, of the chosen pixel). x, y: the action's position in metres; theta: its rotation
    in radians. success: the primitive's sub-task indicator X. progress: the task progress P in [0, 1]
    after the action. explored: whether the action was an exploratory (not greedy) choice.

    Its JSON form is flat: the action's four fields first (``primitive``, ``rotation``, ``row``, ``col``), then
    the others.
    """

    action: PixelAction
    x: float
    y: float
    theta: float
    success: bool
    progress: float
    explored: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.action, PixelAction):
            raise RomannetError(f"'action' must be a PixelAction, got {_show(self.action)}")
        for name, value in zip(("rotation", "row", "col"), self.action.cell, strict=True):
            _int(name, value, 0)
        checked = {
            "x": _float("x", self.x),
            "y": _float("y", self.y),
            "theta": _float("theta", self.theta),
            "success": _bool("success", self.success),
            "progress": _float("progress", self.progress, 0.0, 1.0),
            "explored": _bool("explored", self.explored),
        }
        for name, value in checked.items():
            object.__setattr__(self, name, value)

    def to_json(self) -> dict[str, Any]:
        """The record as a JSON-ready dict with every field."""
        action = self.action
        return {"primitive": action.primitive, "rotation": action.rotation, "row": action.row, "col": action.col,
                **{f.name: getattr(self, f.name) for f in fields(self) if f.name != "action"}}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> ActionRecord:
        """The record from a dict as written by `to_json`; a missing or unknown key, or a bad value, raises
        RomannetError naming it."""
        return _action_from_json(data, "action record")


#: The task variants a trial runs on (``evaluate --split``).
SPLITS = ("train", "test")
#: The keys of an action record's JSON form, in the order written.
ACTION_KEYS = ("primitive", "rotation", "row", "col", *(f.name for f in fields(ActionRecord) if f.name != "action"))


@dataclass(frozen=True)
class TrialRecord:
    """One evaluation trial (a test run of one case).

    task: the task's name. case: the test case (e.g. "clutter-10", an arrangement's name, "stack-4").
    run: the run's index within its case. seed: the run's random seed. policy: the policy's name.
    ideal_actions: this trial's ideal number of actions (clutter and arrangements: the number of objects of
    the case; stacking to height h: 2 (h - 1)). done: the task's goal was reached. cutoff: the trial was
    ended by 10 consecutive failed actions. step_cap: the trial was ended by the step cap. actions: the
    executed actions, in order. wall_time_s: the trial's wall-clock time in seconds. split: the task's variant
    the trial ran on, "train" or "test" (``evaluate --split``; a replay must reset to it), None in a record
    written before the split was recorded (the one key a record may lack).

    A trial that reached its goal (done) cannot also have been ended by the cutoff or the step cap.
    """

    task: str
    case: str
    run: int
    seed: int
    policy: str
    ideal_actions: int
    done: bool
    cutoff: bool
    step_cap: bool
    actions: list[ActionRecord]
    wall_time_s: float
    split: str | None = None

    def __post_init__(self) -> None:
        if isinstance(self.actions, str | bytes | Mapping) or not isinstance(self.actions, Iterable):
            raise RomannetError(f"'actions' must be a list of ActionRecord, got {_show(self.actions)}")
        actions = list(self.actions)
        for index, action in enumerate(actions):
            if not isinstance(action, ActionRecord):
                raise RomannetError(f"'actions[{index}]' must be an ActionRecord, got {_show(action)}")
        checked = {
            "task": _str("task", self.task),
            "case": _str("case", self.case),
            "run": _int("run", self.run, 0),
            "seed": _int("seed", self.seed),
            "policy": _str("policy", self.policy),
            "ideal_actions": _int("ideal_actions", self.ideal_actions, 1),
            "done": _bool("done", self.done),
            "cutoff": _bool("cutoff", self.cutoff),
            "step_cap": _bool("step_cap", self.step_cap),
            "actions": actions,
            "wall_time_s": _float("wall_time_s", self.wall_time_s, 0.0),
            "split": self.split,
        }
        if self.split not in (None, *SPLITS):
            raise RomannetError(f"'split' must be one of {', '.join(SPLITS)}, got {_show(self.split)}")
        if checked["done"] and checked["cutoff"]:
            raise RomannetError("'done' and 'cutoff' are both true: a trial ended by the cutoff did not reach its goal")
        if checked["done"] and checked["step_cap"]:
            raise RomannetError(
                "'done' and 'step_cap' are both true: a trial ended by the step cap did not reach its goal"
            )
        for name, value in checked.items():
            object.__setattr__(self, name, value)

    def to_json(self) -> dict[str, Any]:
        """The record as a JSON-ready dict with every field (actions as a list of dicts)."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["actions"] = [action.to_json() for action in self.actions]
        return out

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> TrialRecord:
        """The record from a dict as written by `to_json`; a missing or unknown key, or a bad value, raises
        RomannetError naming it (and, inside an action, the action's index)."""
        return _trial_from_json(data, "trial record")


def _action_from_json(data: Any, where: str) -> ActionRecord:
    _check_keys(data, ACTION_KEYS, where)
    try:
        if data["primitive"] not in PRIMITIVES:
            raise RomannetError(f"'primitive' must be one of {', '.join(PRIMITIVES)}, got {_show(data['primitive'])}")
        cell = {name: _int(name, data[name], 0) for name in ("rotation", "row", "col")}
        others = {key: value for key, value in data.items() if key not in ("primitive", *cell)}
        return ActionRecord(PixelAction(data["primitive"], **cell), **others)
    except RomannetError as exc:
        raise RomannetError(f"{where}: {exc}") from None


def _trial_from_json(data: Any, where: str) -> TrialRecord:
    _check_keys(data, (f.name for f in fields(TrialRecord)), where, optional=("split",))
    raw_actions = data["actions"]
    if not isinstance(raw_actions, list):
        raise RomannetError(f"{where}: 'actions' must be a list, got {_show(raw_actions)}")
    actions = [_action_from_json(item, f"{where}: actions[{index}]") for index, item in enumerate(raw_actions)]
    try:
        return TrialRecord(**{**data, "actions": actions})
    except RomannetError as exc:
        raise RomannetError(f"{where}: {exc}") from None


def write_trials(path: str | Path, records: Iterable[TrialRecord]) -> int:
    """Append `records` to the JSONL file at `path` (created, with its folders, if absent), one line per
    record, flushing after each line so that an interrupted evaluation keeps the trials already written.
    Returns the number of records written.

    If the file's last line is incomplete (a write that was cut off), the new records start on a new line,
    so they stay whole; `read_trials` then refuses the incomplete line, naming it.
    """
    path = Path(path)
    records = list(records)
    for index, record in enumerate(records):
        if not isinstance(record, TrialRecord):
            raise TypeError(f"records[{index}] is a {type(record).__name__}, not a TrialRecord")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        needs_newline = False
        if path.exists() and path.stat().st_size > 0:
            with path.open("rb") as existing:
                existing.seek(-1, 2)
                needs_newline = existing.read(1) != b"\n"
        with path.open("a", encoding="utf-8") as out:
            if needs_newline:
                out.write("\n")
                out.flush()
            for record in records:
                out.write(json.dumps(record.to_json(), allow_nan=False) + "\n")
                out.flush()
    except OSError as exc:
        raise RomannetError(f"{path}: cannot write trial records ({exc.strerror or exc})") from None
    return len(records)


def read_trials(path: str | Path) -> list[TrialRecord]:
    """The trial records of the JSONL file at `path`, in file order. Blank lines are skipped; a line that is
    not UTF-8 JSON, or not a valid trial record, is refused with one line naming the file and line number."""
    path = Path(path)
    records: list[TrialRecord] = []
    try:
        with path.open("rb") as source:
            for number, raw in enumerate(source, start=1):
                where = f"{path}, line {number}"
                try:
                    text = raw.decode("utf-8")
                except UnicodeDecodeError:
                    raise RomannetError(f"{where}: not UTF-8 text") from None
                if not text.strip():
                    continue
                try:
                    data = json.loads(text)
                except json.JSONDecodeError as exc:
                    raise RomannetError(f"{where}: not valid JSON ({exc.msg} at column {exc.colno})") from None
                records.append(_trial_from_json(data, where))
    except FileNotFoundError:
        raise RomannetError(f"{path}: no such trial file") from None
    except OSError as exc:
        raise RomannetError(f"{path}: cannot read trial records ({exc.strerror or exc})") from None
    return records


# --- the trials of an evaluation ---


def evaluation_cases(task_name: str, task: Task, case: str | None) -> list[str | None]:
    """The cases an evaluation of ``task_name`` runs, in order: challenging-arrangements runs every case of its
    arrangement file (``case``: that one only), any other task its one scene (None)."""
    if case is not None and task_name != ARRANGEMENTS_TASK:
        raise RomannetError(f"--case applies to {ARRANGEMENTS_TASK} only")
    if task_name != ARRANGEMENTS_TASK:
        return [None]
    from romannet.sim.arrangements import find_case

    return [find_case(task.cases, case).name] if case else [c.name for c in task.cases]


def planned_case(record: TrialRecord) -> str | None:
    """The case ``evaluation_cases`` gave the trial of ``record``: an arrangement's name for challenging-arrangements,
    None for the other tasks (whose recorded case, "clutter-10", names the one scene they draw)."""
    return record.case if record.task == ARRANGEMENTS_TASK else None


def finished_trials(out: Path, config: Any, policy: str, seeds: set[int],
                    split: str | None = None) -> dict[int, TrialRecord]:
    """The finished trial records in ``out`` that ``evaluate --resume`` keeps, by seed: the evaluation there must
    have had this configuration (``config``, a configuration dataclass) and policy and the plan's seeds, and,
    where ``split`` is given, that split (a record written before trials recorded theirs is taken as it is). The
    provenance saved beside the configuration is not compared, and keys the saved one lacks take their defaults:
    options added to the package since keep the behaviour from before them (their defaults are that behaviour), so
    an evaluation stopped before an upgrade resumes after it. A last line cut off mid-write is dropped."""
    trials_path, saved = out / TRIALS_NAME, out / "config.json"
    if not trials_path.exists():
        return {}
    earlier = _saved_config(saved, type(config)) if saved.exists() else None
    difference = None if earlier is None else first_difference(earlier, as_dict(config))
    if earlier is None or difference is not None:
        which = "" if difference is None else (f" ({difference[0]}={json.dumps(difference[1])} there, "
                                               f"{json.dumps(difference[2])} here)")
        raise RomannetError(f"--resume: {out} holds an evaluation of another configuration{which}; evaluate into "
                            "another --out, or without --resume")
    text = trials_path.read_text(encoding="utf-8")
    finished = whole_lines(text)
    if finished != text:  # the trial being written when the evaluation stopped
        write_text_atomically(trials_path, finished)
    records = read_trials(trials_path)
    for record in records:
        if record.policy != policy or record.seed not in seeds:
            raise RomannetError(f"--resume: {trials_path} holds a trial of policy {record.policy!r}, seed "
                                f"{record.seed}, not of this evaluation; evaluate into another --out")
        if split is not None and record.split not in (None, split):
            raise RomannetError(f"--resume: {trials_path} holds trials of the {record.split} split, not the {split} "
                                "one asked for; evaluate into another --out, or with --split "
                                f"{record.split}")
    return {record.seed: record for record in records}


def _saved_config(path: Path, cls: type) -> dict[str, Any] | None:
    """The configuration saved in an evaluation's config.json as dataclass ``cls`` gives it, missing keys at their
    defaults (None where it is no JSON object or no configuration of ``cls``)."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict):
        return None
    try:
        return as_dict(build(cls, without_provenance(data)))
    except RomannetError:
        return None
