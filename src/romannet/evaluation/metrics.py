"""The paper's three metrics of an evaluation's trial records (`romannet.evaluation.records`), its summary and table.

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
"""

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from romannet.errors import RomannetError
from romannet.evaluation.records import TrialRecord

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


def _trials(records: Iterable[TrialRecord]) -> list[TrialRecord]:
    records = list(records)
    for index, record in enumerate(records):
        if not isinstance(record, TrialRecord):
            raise TypeError(f"records[{index}] is a {type(record).__name__}, not a TrialRecord")
    return records


def trial_pick_success(record: TrialRecord) -> float | None:
    """Successful picks / pick attempts of one trial (every "pick" action counts as an attempt, a successful
    one when its sub-task indicator X is set); None if the trial attempted no pick."""
    picks = [taken.success for taken in record.actions if taken.action.primitive == "pick"]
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
