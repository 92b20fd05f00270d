"""Trial records of an evaluation (one JSON object per line of `trials.jsonl`) and the paper's three metrics.

The metrics are those of the paper's "Evaluation Metrics" subsection, which follows VPG and SPOT's evaluate
scripts:

- completion rate: the fraction of trials that reached the task's goal, that is, that ended neither by 10
  consecutive failed actions (the cutoff) nor by the step cap;
- pick success rate: the mean over trials of successful picks / pick attempts, over the trials that attempted
  at least one pick;
- action efficiency: the mean over completed trials of min(1, ideal actions / actions taken), where the ideal
  is the trial's own: the number of objects of its case for clutter removal and the arrangements, 2 (h - 1)
  for stacking to height h.

Partial-credit tasks (the Ravens tasks, whose P is the episode's partial-credit total) add two metrics, as
Transporter Networks report them: the mean reward, the mean over trials of the total at the trial's end (the P
of its last action), and the success rate, the fraction of trials whose total exceeds 0.99.

Two departures from the anchors, both deliberate. SPOT's preset evaluation divided every trial's action count
into the ideal of the last preset it had loaded, so all cases but the last were scored against the wrong
object count; here each `TrialRecord` carries its own `ideal_actions` and the efficiency of a trial is
computed from that trial's record only. And a trial that took fewer actions than the ideal (a push that
cleared two objects, say) is capped at an efficiency of 1 instead of counting above 100 %.

Records are validated on construction (types, ranges, and that a trial that reached its goal was not also
ended by the cutoff or the step cap), so a file that reads back is one the metrics can use. Reading and
writing are strict: every field is written, a missing or unknown key is refused, and a bad line is refused
with one line naming the file and the line number.
"""

import json
import math
import numbers
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from romannet.errors import RomannetError
from romannet.sim import PRIMITIVES

SUMMARY_KEYS: tuple[str, ...] = (
    "task",
    "policy",
    "runs",
    "completion_rate",
    "pick_success_rate",
    "action_efficiency",
    "cases_fully_completed",
    "cases",
)
CASE_KEYS: tuple[str, ...] = ("case", "runs", "completion_rate", "pick_success_rate", "action_efficiency")
#: What a partial-credit task's summary (and each of its cases) adds.
CREDIT_KEYS: tuple[str, ...] = ("mean_reward", "success_rate")
#: A trial of a partial-credit task succeeds when its total exceeds this.
SUCCESS_THRESHOLD = 0.99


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


def _check_keys(data: Any, cls: type, where: str) -> None:
    """Refuse anything but a JSON object with exactly the dataclass's fields as keys."""
    if not isinstance(data, Mapping):
        raise RomannetError(f"{where}: expected a JSON object, got {type(data).__name__}")
    names = [f.name for f in fields(cls)]
    unknown = [key for key in data if key not in names]
    if unknown:
        listed = ", ".join(_show(key) for key in unknown)
        raise RomannetError(f"{where}: unknown key{'s' if len(unknown) > 1 else ''} {listed}")
    missing = [name for name in names if name not in data]
    if missing:
        listed = ", ".join(f"'{name}'" for name in missing)
        raise RomannetError(f"{where}: missing key{'s' if len(missing) > 1 else ''} {listed}")


# --- records ---


@dataclass(frozen=True)
class ActionRecord:
    """One executed action of a trial.

    primitive: "push", "pick" or "place". rotation, row, col: the index of the chosen rotation and the map
    cell (row i, column j) of the chosen pixel. x, y: the action's position in metres; theta: its rotation
    in radians. success: the primitive's sub-task indicator X. progress: the task progress P in [0, 1]
    after the action. explored: whether the action was an exploratory (not greedy) choice.
    """

    primitive: str
    rotation: int
    row: int
    col: int
    x: float
    y: float
    theta: float
    success: bool
    progress: float
    explored: bool = False

    def __post_init__(self) -> None:
        if self.primitive not in PRIMITIVES:
            raise RomannetError(f"'primitive' must be one of {', '.join(PRIMITIVES)}, got {_show(self.primitive)}")
        checked = {
            "rotation": _int("rotation", self.rotation, 0),
            "row": _int("row", self.row, 0),
            "col": _int("col", self.col, 0),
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
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> "ActionRecord":
        """The record from a dict as written by `to_json`; a missing or unknown key, or a bad value, raises
        RomannetError naming it."""
        return _action_from_json(data, "action record")


@dataclass(frozen=True)
class TrialRecord:
    """One evaluation trial (a test run of one case).

    task: the task's name. case: the test case (e.g. "clutter-10", an arrangement's name, "stack-4").
    run: the run's index within its case. seed: the run's random seed. policy: the policy's name.
    ideal_actions: this trial's ideal number of actions (clutter and arrangements: the number of objects of
    the case; stacking to height h: 2 (h - 1)). done: the task's goal was reached. cutoff: the trial was
    ended by 10 consecutive failed actions. step_cap: the trial was ended by the step cap. actions: the
    executed actions, in order. wall_time_s: the trial's wall-clock time in seconds.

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
        }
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
    def from_json(cls, data: Mapping[str, Any]) -> "TrialRecord":
        """The record from a dict as written by `to_json`; a missing or unknown key, or a bad value, raises
        RomannetError naming it (and, inside an action, the action's index)."""
        return _trial_from_json(data, "trial record")


def _action_from_json(data: Any, where: str) -> ActionRecord:
    _check_keys(data, ActionRecord, where)
    try:
        return ActionRecord(**data)
    except RomannetError as exc:
        raise RomannetError(f"{where}: {exc}") from None


def _trial_from_json(data: Any, where: str) -> TrialRecord:
    _check_keys(data, TrialRecord, where)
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


def whole_lines(text: str) -> str:
    """``text`` up to and including its last newline: the lines of a JSONL file that were written to their end
    (a last line cut off mid-write, when a run stopped, is dropped)."""
    return text[: text.rfind("\n") + 1]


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


# --- metrics ---


def _trials(records: Iterable[TrialRecord]) -> list[TrialRecord]:
    records = list(records)
    for index, record in enumerate(records):
        if not isinstance(record, TrialRecord):
            raise TypeError(f"records[{index}] is a {type(record).__name__}, not a TrialRecord")
    return records


def trial_pick_success(record: TrialRecord) -> float | None:
    """Successful picks / pick attempts of one trial (every "pick" action counts as an attempt, a successful
    one when its sub-task indicator X is set); None if the trial attempted no pick."""
    picks = [action.success for action in record.actions if action.primitive == "pick"]
    if not picks:
        return None
    return sum(picks) / len(picks)


def trial_action_efficiency(record: TrialRecord) -> float | None:
    """min(1, ideal_actions / actions taken) of one trial, with the trial's own ideal; every executed action
    (push, pick or place) counts. None if the trial did not complete. A completed trial with no action at all
    (its goal held from the start) scores 1."""
    if not record.done:
        return None
    taken = len(record.actions)
    if taken == 0:
        return 1.0
    return min(1.0, record.ideal_actions / taken)


def completion_rate(records: Iterable[TrialRecord]) -> float:
    """Completion rate: the trials whose goal was reached (done), that is, that finished without the cutoff of
    10 consecutive failed actions and before the step cap, divided by the number of trials. In [0, 1].

    Raises RomannetError if there are no trials.
    """
    records = _trials(records)
    if not records:
        raise RomannetError("no trial records: the completion rate needs at least one trial")
    return sum(record.done for record in records) / len(records)


def pick_success_rate(records: Iterable[TrialRecord]) -> float:
    """Pick success rate: the mean over trials of (successful picks / pick attempts) of each trial. Trials with
    no pick attempt are left out of the mean; 0.0 if no trial attempted a pick. In [0, 1].

    Every trial counts, completed or not (a trial's pick successes are its own whatever its outcome).
    """
    ratios = [ratio for ratio in map(trial_pick_success, _trials(records)) if ratio is not None]
    if not ratios:
        return 0.0
    return math.fsum(ratios) / len(ratios)


def action_efficiency(records: Iterable[TrialRecord]) -> float:
    """Action efficiency: the mean over COMPLETED trials (done) of min(1, ideal_actions / number of actions
    taken); 0.0 if no trial completed. In [0, 1].

    Uncompleted trials (ended by the cutoff or the step cap) are excluded, as VPG evaluated the action
    efficiency of the runs that finished the task. The ideal is per trial: each record carries its own
    `ideal_actions` (its case's object count, or 2 (h - 1) for stacking to height h). The anchor SPOT used
    the last preset's object count for every trial; that bug is avoided here because each record carries
    its own ideal. The min(1, ...) cap keeps a trial that beat the ideal (a push clearing two objects, say)
    at 100 %.
    """
    scores = [score for score in map(trial_action_efficiency, _trials(records)) if score is not None]
    if not scores:
        return 0.0
    return math.fsum(scores) / len(scores)


def trial_total_reward(record: TrialRecord) -> float:
    """A partial-credit trial's total at its end: the P of its last action (0 before any action)."""
    return record.actions[-1].progress if record.actions else 0.0


def mean_reward(records: Iterable[TrialRecord]) -> float:
    """The mean over trials of each trial's total reward (partial-credit tasks). In [0, 1].

    Raises RomannetError if there are no trials.
    """
    records = _trials(records)
    if not records:
        raise RomannetError("no trial records: the mean reward needs at least one trial")
    return math.fsum(map(trial_total_reward, records)) / len(records)


def success_rate(records: Iterable[TrialRecord]) -> float:
    """The fraction of trials whose total reward exceeds 0.99 (partial-credit tasks). In [0, 1].

    Raises RomannetError if there are no trials.
    """
    records = _trials(records)
    if not records:
        raise RomannetError("no trial records: the success rate needs at least one trial")
    return sum(trial_total_reward(record) > SUCCESS_THRESHOLD for record in records) / len(records)


def _credit(records: list[TrialRecord], partial_credit: bool) -> dict[str, float]:
    if not partial_credit:
        return {}
    return {"mean_reward": float(mean_reward(records)), "success_rate": float(success_rate(records))}


def summarise(
    records: Iterable[TrialRecord], task: str, policy: str, partial_credit: bool = False
) -> dict[str, Any]:
    """The evaluation summary of one task and policy, JSON-ready:

    {"task", "policy", "runs": total trials, "completion_rate", "pick_success_rate", "action_efficiency",
    "cases_fully_completed": "k/n", "cases": [{"case", "runs", "completion_rate", "pick_success_rate",
    "action_efficiency"}, ...]}

    The overall rates are pooled over all trials (not averaged over cases); the cases are listed in the order
    of their first trial; cases_fully_completed is the number of cases all of whose runs completed over the
    number of cases. Rates are floats in [0, 1], computed with `completion_rate`, `pick_success_rate` and
    `action_efficiency`. With ``partial_credit`` (a task whose P is its partial-credit total) the summary and each
    case add "mean_reward" and "success_rate" (`mean_reward`, `success_rate`).

    Raises RomannetError if there are no trials, if a trial's task or policy is not `task` / `policy` (so that
    two evaluations are never pooled by mistake), or if a case has two trials with the same run index (a
    trial file appended to twice).
    """
    records = _trials(records)
    if not records:
        raise RomannetError(f"no trial records to summarise for task '{task}', policy '{policy}'")
    by_case: dict[str, list[TrialRecord]] = {}
    seen: set[tuple[str, int]] = set()
    for record in records:
        if record.task != task:
            raise RomannetError(f"case '{record.case}' run {record.run} is a '{record.task}' trial, not '{task}'")
        if record.policy != policy:
            raise RomannetError(
                f"case '{record.case}' run {record.run} was run by policy '{record.policy}', not '{policy}'"
            )
        if (record.case, record.run) in seen:
            raise RomannetError(f"case '{record.case}' has run {record.run} twice")
        seen.add((record.case, record.run))
        by_case.setdefault(record.case, []).append(record)
    cases = [
        {
            "case": name,
            "runs": len(trials),
            "completion_rate": float(completion_rate(trials)),
            "pick_success_rate": float(pick_success_rate(trials)),
            "action_efficiency": float(action_efficiency(trials)),
            **_credit(trials, partial_credit),
        }
        for name, trials in by_case.items()
    ]
    fully = sum(all(record.done for record in trials) for trials in by_case.values())
    return {
        "task": task,
        "policy": policy,
        "runs": len(records),
        "completion_rate": float(completion_rate(records)),
        "pick_success_rate": float(pick_success_rate(records)),
        "action_efficiency": float(action_efficiency(records)),
        "cases_fully_completed": f"{fully}/{len(by_case)}",
        "cases": cases,
        **_credit(records, partial_credit),
    }


def format_table(summary: Mapping[str, Any]) -> str:
    """A plain-text table of a `summarise` result: a title line, one row per case and an "all" row, with the
    columns case, runs, completion %, pick success %, action efficiency %, then the cases-fully-completed
    line. Percentages have one decimal. A plain str, so it prints with or without `rich`.

    Raises RomannetError if `summary` lacks a key of the summary structure.
    """
    missing = [key for key in SUMMARY_KEYS if key not in summary]
    if missing:
        raise RomannetError(
            f"not an evaluation summary: missing key{'s' if len(missing) > 1 else ''} "
            + ", ".join(f"'{key}'" for key in missing)
        )
    for index, case in enumerate(summary["cases"]):
        absent = [key for key in CASE_KEYS if key not in case]
        if absent:
            raise RomannetError(f"not an evaluation summary: cases[{index}] lacks '{absent[0]}'")

    def row(entry: Mapping[str, Any], name: str) -> list[str]:
        return [
            name,
            str(entry["runs"]),
            f"{100.0 * entry['completion_rate']:.1f}",
            f"{100.0 * entry['pick_success_rate']:.1f}",
            f"{100.0 * entry['action_efficiency']:.1f}",
        ]

    header = ["case", "runs", "completion %", "pick success %", "action efficiency %"]
    body = [row(case, str(case["case"])) for case in summary["cases"]]
    total = row(summary, "all")
    widths = [max(len(line[column]) for line in [header, *body, total]) for column in range(len(header))]

    def render(cells: Sequence[str]) -> str:
        first = cells[0].ljust(widths[0])
        rest = [cell.rjust(width) for cell, width in zip(cells[1:], widths[1:], strict=True)]
        return "  ".join([first, *rest]).rstrip()

    rule = "  ".join("-" * width for width in widths)
    lines = [
        f"task: {summary['task']}  policy: {summary['policy']}",
        render(header),
        rule,
        *(render(cells) for cells in body),
        rule,
        render(total),
        f"cases fully completed: {summary['cases_fully_completed']}",
    ]
    if all(key in summary for key in CREDIT_KEYS):
        lines.append(f"mean reward: {summary['mean_reward']:.3f}  success: {100.0 * summary['success_rate']:.1f}%")
    return "\n".join(lines)
