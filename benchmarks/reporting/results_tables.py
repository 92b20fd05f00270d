"""docs/results.md and its plots, generated from the records in benchmarks/results/ (never edited by hand).

    python -m benchmarks.reporting.results_tables tables

Tables I-III and the Fig. 4 ablation come from the paper-*.json records of ``benchmarks.experiments.paper_results``
(whose experiment definitions this module reads), Table V and its learning curves from the table5-LEARNER-T-N.json
records of ``benchmarks.experiments.table5``, the compute table from compute.json (``benchmarks.timings.compute``). The
paper's own figures (its Tables I-III, simulation, GPU, about 2,000 training iterations at 224 x 224) stand beside
ours for reference. The hand-written findings, docs/findings.md, are linked from the generated page, not pasted in.
"""

from __future__ import annotations

import argparse
import json
import statistics
from collections.abc import Callable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from benchmarks.common import RESULTS, cpu_name
from benchmarks.experiments import table5
from benchmarks.experiments.paper_results import (
    ABLATION_GOAL,
    ABLATIONS,
    ADOPTED,
    ADOPTED_IN_EVALUATION,
    DIAGNOSTIC_ROTATIONS,
    EARLIER,
    ITERATIONS,
    RUNS,
    diagnostics,
    experiments,
)
from romannet.config import load_config
from romannet.sim.heightmap import MapGrid

DOCS = Path(__file__).parent.parent.parent / "docs"
#: What the evidence says where we fall short: hand-written by whoever ran the experiments, linked from results.md.
FINDINGS = DOCS / "findings.md"

# The paper's tables (mean %): approach -> figures.
PAPER_TABLE_I = {  # completion, pick success, action efficiency; 30 objects
    "Grasping-only": (90.9, 55.8, 55.8), "P+G Reactive": (54.5, 59.4, 47.7), "VPG": (100, 67.7, 60.9),
    "SPOT": (100, 84, 74), "PAC-RoManNet (paper)": (100, 96.2, 94.6)}
PAPER_TABLE_II = {  # cases fully completed, completion, action efficiency
    "Grasp-only": ("-", 40.6, 51.7), "P+G Reactive": ("-", 48.2, 46.4), "VPG": ("5/11", 82.7, 60.1),
    "SPOT": ("7/11", 95, 38), "PAC-RoManNet (paper)": ("10/11", 98.8, 89.4)}
PAPER_TABLE_III = {  # action efficiency at goal heights 2, 3, 4, 5
    "DVP": (35, None, None, None), "SSDA": (62, None, None, None), "VPG": (53, 32, 12, 4),
    "SPOT": (74, 61, 48, 35), "PAC-RoManNet (paper)": (99, 96, 94, 91)}
# Table V (task success, mean %) at 1, 10, 100, 1000 demonstrations: the paper's PAC-RoManNet and Transporter rows.
PAPER_TABLE_V = {
    "align-box-corner": ((62.0, 91.0, 100, 100), (35.0, 85.0, 97.0, 98.3)),
    "assembling-kits": ((56.8, 83.2, 99.4, 99.6), (28.4, 78.6, 90.4, 94.6)),
    "block-insertion": ((100, 100, 100, 100), (100, 100, 100, 100)),
    "manipulating-rope": ((25.7, 87.0, 99.9, 100), (21.9, 73.2, 85.4, 92.1)),
    "packing-boxes": ((96.1, 99.9, 99.9, 100), (56.8, 58.3, 72.1, 81.3)),
    "palletizing-boxes": ((84.2, 98.2, 100, 100), (63.2, 77.4, 91.7, 97.9)),
    "place-red-in-green": ((92.3, 100, 100, 100), (84.5, 100, 100, 100)),
    "stack-block-pyramid": ((23.5, 79.3, 94.6, 97.1), (13.3, 42.6, 56.2, 78.2)),
    "sweeping-piles": ((98.2, 99.1, 99.2, 98.9), (52.4, 74.4, 71.5, 96.1)),
    "towers-of-hanoi": ((98.2, 99.9, 99.9, 99.9), (73.1, 83.9, 97.3, 98.1)),
}
METHOD_LABELS = {"baseline": "baseline (X reward, epsilon-greedy)", "tpg": "TPG reward + epsilon-greedy",
                 "pac-romannet": "TPG + LAE (PAC-RoManNet)", "no-prev-q": "TPG + LAE, no previous-action Q"}
ADOPTED_LABELS = {"xavier-head": "TPG + LAE, Q heads drawn as the other layers",
                  "zero-initial-q": "TPG + LAE, Q heads starting at 0", "all-cells": "TPG + LAE, every cell "
                  "a choice", "no-progress-offset": "TPG + LAE, the paper's P in eq. 3",
                  "no-failure-memory": "TPG + LAE, failed actions not barred",
                  "full-pick-span": "TPG + LAE, picks over a full turn",
                  "no-pick-clearance": "TPG + LAE, picks not kept clear of neighbours (the same runs, evaluated)",
                  "no-clearance-margin": "TPG + LAE, clear picks without room inside the jaws (the same runs, "
                  "evaluated)"}


def _records() -> dict[str, dict]:
    """experiment name -> its record's results, for the experiments recorded so far."""
    found = {}
    for experiment in [*experiments(), *diagnostics()]:
        if experiment.record.exists():
            found[experiment.name] = json.loads(experiment.record.read_text())
    return found


def _group(records: dict[str, dict], prefix: str) -> list[dict]:
    """The records of one experiment over its seeds (names ``{prefix}-s{seed}``)."""
    return [r for name, r in records.items() if name.rsplit("-s", 1)[0] == prefix]


def _stat(values: list[float | None]) -> str:
    """Mean (and spread over seeds) in %, or a dash."""
    values = [v for v in values if v is not None]
    if not values:
        return "-"
    mean = 100 * statistics.fmean(values)
    if len(values) == 1:
        return f"{mean:.1f}"
    return f"{mean:.1f} ± {100 * statistics.stdev(values):.1f}"


def _metric(group: list[dict], label: str, key: str) -> str:
    """A metric over the seeds; action efficiency counts completed trials only, so it is left out of a run that
    completed none."""
    evaluations = [r["results"]["evaluations"][label] for r in group]
    return _stat([e[key] if key != "action_efficiency" or e["completion_rate"] > 0 else None for e in evaluations])


def _metric_cells(group: list[dict], label: str) -> str:
    """A table row's completion, pick success and action efficiency cells of evaluation ``label`` over the seeds."""
    return " | ".join(_metric(group, label, k) for k in ("completion_rate", "pick_success_rate", "action_efficiency"))


def _provenance(group: list[dict]) -> list[str]:
    lines = []
    for record in group:
        r = record["results"]
        machine = record["machine"]
        lines.append(f"- seed {r['seed']}: `{r['train_command']}` ({r['iterations']} iterations, "
                     f"{r['training_wall_time_s'] / 60:.0f} min training with {machine['torch_threads']} torch "
                     f"thread{'s' if machine['torch_threads'] != 1 else ''} on a {machine['cores']}-core "
                     f"{cpu_name(machine)}, {record['date']}); evaluation: "
                     + "; ".join(f"`{e['command']}`" for e in r["evaluations"].values()))
    return lines


def _seeds(group: list[dict]) -> str:
    return f"{len(group)} training seed{'s' if len(group) != 1 else ''}"


#: Our rows' labels: the records of the preset now, and those made with the CPU preset before the learning options.
OURS = "**romannet, CPU preset**"
OURS_EARLIER = "romannet, earlier CPU preset"


def _table_one(records: dict[str, dict], earlier: dict[str, dict]) -> list[str]:
    lines = ["## Table I: dense clutter removal (trained with 10 objects, tested with 30)", "",
             "| approach | completion | pick success | action efficiency |", "|---|---|---|---|"]
    lines += [f"| {name} | {c} | {p} | {e} |" for name, (c, p, e) in PAPER_TABLE_I.items()]
    for label, group in ((OURS_EARLIER, _group(earlier, "clutter")), (OURS, _group(records, "clutter"))):
        if group:
            lines.append(f"| {label} ({_seeds(group)}, {RUNS} runs each) | {_metric_cells(group, 'clutter-30')} |")
    for name, settings in ADOPTED_IN_EVALUATION.items():
        group = _evaluated(_group(records, "clutter"), f"clutter-30-{name}")
        if group:
            lines.append(f"| {OURS}, {ADOPTED_LABELS[name].removeprefix('TPG + LAE, ')} (`{' '.join(settings)}`; "
                         f"{_seeds(group)}) | {_metric_cells(group, f'clutter-30-{name}')} |")
    return [*lines, "", *_provenance(_group(records, "clutter")), ""]


def _evaluated(group: list[dict], label: str) -> list[dict]:
    """The records of ``group`` that hold the evaluation ``label``."""
    return [r for r in group if label in r["results"]["evaluations"]]


def _table_two(records: dict[str, dict], earlier: dict[str, dict]) -> list[str]:
    lines = ["## Table II: the 11 challenging arrangements (the Table I policy, trained on random clutter of 10)", "",
             "| approach | cases 100% completed | completion | action efficiency |", "|---|---|---|---|"]
    lines += [f"| {name} | {k} | {c} | {e} |" for name, (k, c, e) in PAPER_TABLE_II.items()]
    for label, group in ((OURS_EARLIER, _group(earlier, "clutter")), (OURS, _group(records, "clutter"))):
        if group:
            cases = ", ".join(r["results"]["evaluations"]["arrangements"]["cases_fully_completed"] for r in group)
            lines.append(f"| {label} ({_seeds(group)}, {RUNS} runs a case) | {cases} | "
                         + " | ".join(_metric(group, "arrangements", k)
                                      for k in ("completion_rate", "action_efficiency")) + " |")
    return [*lines, ""]


def _table_three(records: dict[str, dict], earlier: dict[str, dict]) -> list[str]:
    goals = (2, 3, 4, 5)
    lines = ["## Table III: block stacking, action efficiency by goal height", "",
             "| approach | stack of 2 | stack of 3 | stack of 4 | stack of 5 |", "|---|---|---|---|---|"]
    lines += [f"| {name} | " + " | ".join("-" if v is None else str(v) for v in row) + " |"
              for name, row in PAPER_TABLE_III.items()]
    for label, source in ((OURS_EARLIER, earlier), (OURS, records)):
        groups = {goal: _group(source, f"stack{goal}") for goal in goals}
        if any(groups.values()):
            for key, what in (("action_efficiency", "action efficiency"), ("completion_rate", "completion"),
                              ("pick_success_rate", "pick success")):
                lines.append(f"| {label}: {what} | "
                             + " | ".join(_metric(groups[g], f"stack-{g}", key) for g in goals) + " |")
    provenance = [line for goal in goals for line in _provenance(_group(records, f"stack{goal}"))]
    return [*lines, "", *provenance, ""]


def _rotation_diagnostic(records: dict[str, dict]) -> list[str]:
    """The stacking-to-4 runs at the CPU preset's rotations beside the same seeds at DIAGNOSTIC_ROTATIONS."""
    rotated = _group(records, f"rotations{DIAGNOSTIC_ROTATIONS}-stack{ABLATION_GOAL}")
    if not rotated:
        return []
    seeds = {r["results"]["seed"] for r in rotated}
    preset = [r for r in _group(records, f"stack{ABLATION_GOAL}") if r["results"]["seed"] in seeds]
    label = f"stack-{ABLATION_GOAL}"
    rotations = load_config("cpu").env.rotations
    lines = [f"## Diagnostic: the rotation step, block stacking to {ABLATION_GOAL}", "",
             f"Not a table row: the Table III runs of the same seeds ({', '.join(map(str, sorted(seeds)))}) beside "
             f"the same training with {DIAGNOSTIC_ROTATIONS} rotations instead of the CPU preset's {rotations}, "
             "everything else equal.", "",
             "| rotations | completion | pick success | action efficiency |", "|---|---|---|---|"]
    for count, group in ((rotations, preset), (DIAGNOSTIC_ROTATIONS, rotated)):
        lines.append(f"| {count} ({_seeds(group)}) | {_metric_cells(group, label)} |")
    return [*lines, "", *_provenance(rotated), ""]


def _ablation_groups(records: dict[str, dict]) -> dict[str, tuple[list[dict], str]]:
    """Row name -> records over seeds and the evaluation to read: the Fig. 4 methods, then the preset's adopted
    settings turned back (in their own runs, or for those that act in evaluations only, in the full method's)."""
    case = f"stack-{ABLATION_GOAL}"
    full = _group(records, f"stack{ABLATION_GOAL}")
    return {**{row: (full if row == "pac-romannet" else _group(records, f"ablation-{row}"), case)
               for row in [*ABLATIONS, *ADOPTED]},
            **{row: (_evaluated(full, f"{case}-{row}"), f"{case}-{row}") for row in ADOPTED_IN_EVALUATION}}


def _completion(point: dict) -> float | None:
    """The fraction of the trials ended in a learning curve's window that reached the goal."""
    return point["trials_completed"] / point["trials_ended"] if point["trials_ended"] else None


def _mean_curve(group: list[dict], key: str | Callable[[dict], float | None]) -> tuple[list[float], list[float]]:
    """The window centres (iterations) of a group's learning curves and the mean over its seeds of ``key`` (a
    point's field, or a function of the point) in each window, NaN where no seed has a value."""
    curve_sets = [r["results"]["curve"] for r in group]
    value = key if callable(key) else (lambda point: point[key])
    x = [(p["start"] + p["end"]) / 2 for p in max(curve_sets, key=len)]
    means = []
    for i in range(len(x)):
        values = [v for c in curve_sets if i < len(c) and (v := value(c[i])) is not None]
        means.append(statistics.fmean(values) if values else float("nan"))
    return x, means


def _ablation_plot(groups: dict[str, list[dict]]) -> Path:
    """Fig. 4 (a): action success rate (solid) and action efficiency (dotted) over training, mean over seeds."""
    figure, axis = plt.subplots(figsize=(8, 4.5))
    for colour, (method, group) in zip(plt.rcParams["axes.prop_cycle"].by_key()["color"], groups.items(), strict=False):
        if not group:
            continue
        for key, style in (("action_success_rate", "-"), ("action_efficiency", ":")):
            axis.plot(*_mean_curve(group, key), style, color=colour,
                      label=f"{METHOD_LABELS[method]}" if style == "-" else None)
    axis.set_xlabel("training iteration")
    axis.set_ylabel("rate (solid: action success, dotted: action efficiency)")
    axis.set_ylim(0, 1)
    axis.set_title(f"Ablation on block stacking to {ABLATION_GOAL} (CPU preset)")
    axis.grid(alpha=0.3)
    axis.legend(fontsize=8)
    figure.tight_layout()
    DOCS.mkdir(exist_ok=True)
    path = DOCS / f"ablation-stack{ABLATION_GOAL}.png"
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def _ablation(records: dict[str, dict]) -> list[str]:
    rows = _ablation_groups(records)
    groups = {row: group for row, (group, _) in rows.items()}
    settings = {**ADOPTED, **ADOPTED_IN_EVALUATION}
    labels = {**METHOD_LABELS,
              **{row: f"{label} (`{' '.join(settings[row])}`)" for row, label in ADOPTED_LABELS.items()}}
    lines = [f"## Fig. 4 ablation: block stacking to {ABLATION_GOAL}", "",
             "Same seeds and budget for each row; greedy evaluation of the final weights. The Fig. 4 methods, then "
             "the full method with one of the CPU preset's settings beyond the paper turned back to the paper's:", "",
             "| method | completion | pick success | action efficiency |", "|---|---|---|---|"]
    for method, (group, case) in rows.items():
        if group:
            lines.append(f"| {labels[method]} ({_seeds(group)}) | {_metric_cells(group, case)} |")
    if any(groups.values()):
        plot = _ablation_plot({method: groups[method] for method in ABLATIONS})
        lines += ["", f"![ablation learning curves]({plot.name})", "",
                  f"Training curves of the Fig. 4 methods over windows of {group_window(groups)} iterations: solid "
                  "lines the fraction of actions whose primitive succeeded, dotted lines the action efficiency of "
                  "the trials completed in the window, mean over seeds."]
    provenance = [line for row, group in groups.items() if row != "pac-romannet" and row not in ADOPTED_IN_EVALUATION
                  for line in _provenance(group)]
    return [*lines, "", *provenance, ""]


#: The runs whose learning curves are compared with the earlier preset's: the Table I run and Table III's heights.
CURVE_CASES = {"clutter": "clutter removal, 10 objects", **{f"stack{g}": f"stacking to {g}" for g in (2, 3, 4, 5)}}


def _earlier_records() -> dict[str, dict]:
    """experiment name -> record, of the tables' runs made with the CPU preset before the learning options."""
    return {path.stem.removeprefix("paper-"): json.loads(path.read_text())
            for path in sorted(EARLIER.glob("paper-*.json"))}


def _learning_curves_plot(shown: dict[str, tuple[list[dict], list[dict]]]) -> Path:
    """Per case (a column): pick success (top) and the fraction of ended trials completed (bottom) over training,
    mean over seeds, the preset now against the earlier one."""
    figure, axes = plt.subplots(2, len(shown), figsize=(3.2 * len(shown), 6), sharex=True, sharey=True,
                                squeeze=False)
    rows = (("pick_success_rate", "pick success"), (_completion, "trials completed / ended"))
    for column, (case, (now, before)) in enumerate(shown.items()):
        for row, (key, what) in enumerate(rows):
            axis = axes[row][column]
            for group, style, label in ((before, {"color": "grey", "linestyle": "--"}, "earlier preset"),
                                        (now, {"color": "C0"}, "preset now")):
                if group:
                    axis.plot(*_mean_curve(group, key), **style, label=f"{label} ({len(group)} seeds)")
            axis.set_ylim(0, 1)
            axis.grid(alpha=0.3)
            axis.set_title(CURVE_CASES[case] if row == 0 else "", fontsize=9)
            axis.set_ylabel(what if column == 0 else "")
            axis.set_xlabel("training iteration" if row == 1 else "")
            axis.legend(fontsize=7)
    figure.tight_layout()
    DOCS.mkdir(exist_ok=True)
    path = DOCS / "learning-curves.png"
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def _learning_curves(records: dict[str, dict], earlier: dict[str, dict]) -> list[str]:
    """The Table I and III runs' learning curves against the same runs' records before the learning options."""
    shown = {case: pair for case in CURVE_CASES if any(pair := (_group(records, case), _group(earlier, case)))}
    if not any(before for _, before in shown.values()):
        return []
    plot = _learning_curves_plot(shown)
    return ["## Learning curves: the CPU preset now against the earlier one", "",
            f"![learning curves]({plot.name})", "",
            "Mean over training seeds, windows of "
            f"{group_window({case: now + before for case, (now, before) in shown.items()})} iterations: the runs of "
            "Tables I and III (solid) beside the same runs made with the CPU preset before the learning options "
            f"(dashed; their records are in `benchmarks/results/{EARLIER.name}/`, see its README).", ""]


def group_window(groups: dict[str, list[dict]]) -> int:
    return next(r["results"]["curve_window"] for group in groups.values() for r in group)


#: Our Table V rows (``table5 run --learner``): the paper's two learners, then variants of ours.
TABLE_V_LEARNERS = {"pac-romannet": "PAC-RoManNet", "transporter": "Transporter",
                    "pac-romannet-pick-crop": "PAC-RoManNet, pick-centred place (ours)"}
#: The rows whose cells at 1 and 10 demonstrations the table lists while they are missing (the paper's).
TABLE_V_OWED = ("pac-romannet", "transporter")
#: How each demonstrations count's curve is drawn in docs/table5-curves.png (the learner gives the colour).
CURVE_STYLES = {1: "o-", 10: "s--", 100: "^:", 1000: "d-."}


def _table_five_records() -> dict[tuple[str, str, int], dict]:
    """(learner, task, demonstrations) -> record, of the Table V cells recorded so far (table5-LEARNER-T-N.json; a
    row's push task's, its ``push_row``'s)."""
    paths = {(learner, task, n): table5.record_path(table5.cell_row(learner, task), task, n)
             for learner in TABLE_V_LEARNERS for task in PAPER_TABLE_V for n in table5.DEMOS}
    return {cell: json.loads(path.read_text()) for cell, path in paths.items() if path.exists()}


def _own_cells(records: dict[tuple[str, str, int], dict]) -> dict[tuple[str, str, int], dict]:
    """The cells of ``records`` whose row trained them, each run once (not a row's push task's, its
    ``push_row``'s)."""
    return {cell: record for cell, record in records.items() if table5.cell_row(cell[0], cell[1]) == cell[0]}


def _table_five_cell(results: dict, shared: str = "") -> str:
    """A cell of ours: the last checkpoint's mean test reward (%) and the budget it had, the iterations it reached
    and, when the time cap stopped it, the cap (``shared``: whose cell it is, where another row's)."""
    budget = results["budget"]
    cap = f", {budget['minutes']:g}-min cap" if budget["stopped_by_time"] else ""
    return f"{100 * results['mean_reward']:.1f} ({budget['iterations_reached']} it.{cap}{shared})"


def _table_five_provenance(cell: tuple[str, str, int], record: dict) -> str:
    learner, task, n = cell
    r, budget = record["results"], record["results"]["budget"]
    stop = f", stopped by the {budget['minutes']:g}-minute cap" if budget["stopped_by_time"] else ""
    return (f"- {TABLE_V_LEARNERS[learner]}, {task}, {n} demos (budget {budget['iterations']} iterations or "
            f"{budget['minutes']:g} min; {budget['iterations_reached']} iterations in {budget['training_minutes']:g} "
            f"min{stop}; {record['date']}): `{r['train_command']}`; the last checkpoint: "
            f"`{r['evaluate_commands'][-1]}`")


def _table_five_plot(records: dict[tuple[str, str, int], dict]) -> Path:
    """docs/table5-curves.png: per task a panel of the mean test reward over training iterations, a line per
    learner (colour) and demonstrations count (marker and line style)."""
    tasks = list(PAPER_TABLE_V)
    columns = 5
    figure, axes = plt.subplots(-(-len(tasks) // columns), columns, figsize=(3 * columns, 5.5), sharey=True,
                                squeeze=False)
    colours = dict(zip(TABLE_V_LEARNERS, plt.rcParams["axes.prop_cycle"].by_key()["color"], strict=False))
    for axis, task in zip(axes.flat, tasks, strict=False):
        for (learner, cell_task, n), record in records.items():
            if cell_task == task:
                curve = record["results"]["curve"]
                axis.plot([p["iteration"] for p in curve], [p["mean_reward"] for p in curve], CURVE_STYLES[n],
                          color=colours[learner], markersize=4, label=f"{TABLE_V_LEARNERS[learner]}, {n} demos")
        axis.set_title(task, fontsize=9)
        axis.set_xscale("log")
        axis.minorticks_off()  # the curve's points as the ticks: log scale's own labels overlap
        axis.set_xticks(table5.CURVE, [f"{point // 1000}k" for point in table5.CURVE])
        axis.set_xlim(table5.CURVE[0] * 0.8, table5.CURVE[-1] * 1.25)  # the same span on every panel, empty or not
        axis.set_ylim(0, 1)
        axis.grid(alpha=0.3)
    for axis in axes[-1]:
        axis.set_xlabel("training iteration")
    for row in axes:
        row[0].set_ylabel("mean test reward")
    handles = {label: handle for axis in axes.flat for handle, label in zip(*axis.get_legend_handles_labels(),
                                                                            strict=True)}
    figure.legend(handles.values(), handles.keys(), loc="lower center", ncol=min(len(handles), 4), fontsize=8)
    figure.tight_layout(rect=(0, 0.08, 1, 1))
    DOCS.mkdir(exist_ok=True)
    path = DOCS / "table5-curves.png"
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def _table_five() -> list[str]:
    """Table V: test reward of the demonstration-trained policies (``benchmarks.experiments.table5``), a row per
    learner, beside the paper's; their learning curves in docs/table5-curves.png."""
    records = _table_five_records()
    learners = [learner for learner in TABLE_V_LEARNERS if any(cell[0] == learner for cell in records)]
    lines = ["## Table V: Ravens-10 from demonstrations (mean test reward %, 100 test episodes on odd seeds)", "",
             "The paper's rows are its task success (mean %) for PAC-RoManNet and Transporter; ours the mean test "
             "reward (the episodes' partial-credit totals) of `romannet train-demos` policies at the ravens-cpu "
             "preset, a row per learner (`python -m benchmarks.experiments.table5 run --learner ...`). Each cell "
             "trained within a budget of iterations or minutes of training, whichever ran out first, and gives "
             "the iterations it reached (it., and the cap when the minutes ran out). A cell's figure is its last "
             "checkpoint's: no checkpoint was chosen, by the test seeds or by training seeds. The 500-iteration "
             f"PAC-RoManNet cells made before these are in `benchmarks/results/{EARLIER.name}/` (see its README).", "",
             "| task | row | 1 | 10 | 100 | 1000 |", "|---|---|---|---|---|---|"]
    for task, (ours_paper, transporter) in PAPER_TABLE_V.items():
        lines.append(f"| {task} | PAC-RoManNet (paper) | " + " | ".join(str(v) for v in ours_paper) + " |")
        lines.append(f"| {task} | Transporter (paper) | " + " | ".join(str(v) for v in transporter) + " |")
        for learner in learners:
            cells = [records.get((learner, task, n)) for n in table5.DEMOS]
            owner = table5.cell_row(learner, task)
            shared = "" if owner == learner else f"; {TABLE_V_LEARNERS[owner]}'s: a push task"
            lines.append(f"| {task} | **romannet {TABLE_V_LEARNERS[learner]}, ravens-cpu** | "
                         + " | ".join("-" if r is None else _table_five_cell(r["results"], shared) for r in cells)
                         + " |")
    if not records:
        return [*lines, "", "No cell recorded yet.", ""]
    first = [f"{TABLE_V_LEARNERS[learner]} {task}/{n}" for learner in TABLE_V_OWED for task in PAPER_TABLE_V
             for n in (1, 10) if (learner, task, n) not in records]
    if first:
        lines += ["", f"Not yet recorded at 1 and 10 demonstrations ({len(first)} cells, learner task/demos): "
                  + ", ".join(first) + "."]
    plot = _table_five_plot(_own_cells(records))
    lines += ["", f"![Table V learning curves]({plot.name})", "",
              "The learning curves: each cell's mean test reward at its kept checkpoints (1,000, 2,000, 5,000 and "
              "10,000 iterations, as far as its budget went, and the one it stopped at), the last one on the 100 "
              "test episodes of the table, the earlier ones on the first few of them (the record's "
              "`curve_episodes`)."]
    return [*lines, "", *(_table_five_provenance(cell, record) for cell, record in _own_cells(records).items()), ""]


def _compute() -> list[str]:
    path = RESULTS / "compute.json"
    if not path.exists():
        return []
    record = json.loads(path.read_text())
    lines = ["## Compute: one decision, ours and the anchor's way, same weights, same process", "",
             f"`{record['command']}`, {record['date']}, {record['machine']['cores']} cores of an "
             f"{cpu_name(record['machine'])}, torch {record['machine']['torch']}.", "",
             "The decision with an empty gripper: the push and pick networks."]
    rows = [(preset, record["results"][preset]) for preset in ("cpu", "paper") if preset in record["results"]]
    extra = all("place" in r and "bound" in r for _, r in rows)  # records from before compute timed them lack them
    if extra:
        lines[-1] += (" Beside it, the place decision (the place network alone) and the bound: the speed-up ours "
                      "would reach at 100% of the roofline, and the fraction of it that 3x needs.")
    lines += ["", "| preset | map (padded) | rotations x ch | ours (s) | anchor's way (s) | ours / anchor speed-up | "
              "ours, fraction of matmul roofline |" + (" place decision (s), speed-up | bound: speed-up, fraction for "
                                                      "3x |" if extra else ""),
              "|---|---|---|---|---|---|---|" + ("---|---|" if extra else "")]
    for preset, r in rows:
        line = (f"| {preset} | {r['map']} ({r['padded']['ours']}) | {r['rotations']} x {r['channels']} | "
                f"{r['ours_s']:.3f} | {r['anchor_s']:.3f} | {r['ratio']:.2f}x | "
                f"{100 * r['ours_roofline_fraction']:.0f}% |")
        if extra:
            place, bound = r["place"], r["bound"]
            line += (f" {place['s']:.3f}, {place['ratio']:.2f}x | {bound['ratio_at_roofline']:.2f}x, "
                     f"{100 * bound['roofline_fraction_for_target_ratio']:.0f}% |")
        lines.append(line)
    fast = [(preset, record["results"][preset]["bfloat16"]) for preset in ("cpu", "paper")
            if "bfloat16" in record["results"].get(preset, {})]
    if fast:
        lines += ["", "Ours with `--set model.precision=bfloat16` (the anchor's way stays float32, as RoManNet and VPG "
                  "run):", "",
                  "| preset | ours, bfloat16 (s) | speed-up over the anchor's way | over ours in float32 | "
                  "fraction of a bfloat16 matmul's roofline | largest difference / spread of the maps |",
                  "|---|---|---|---|---|---|"]
        lines += [f"| {preset} | {f['s']:.3f} | {f['ratio']:.2f}x | {f['speed_up_over_float32']:.2f}x | "
                  f"{100 * f['roofline_fraction']:.0f}% | {100 * f['max_abs_difference'] / f['q_spread']:.1f}% |"
                  for preset, f in fast]
    return [*lines, "", "Targets: at least 3x faster than the anchor's way on the CPU, at least 40% of the "
            "roofline.", ""]


def _preset_summary(preset: str) -> str:
    """A preset's map, rotations and network width in words, read from the preset itself."""
    config = load_config(preset)
    h, w = MapGrid(config.sim.heightmap.resolution, config.sim.workspace).shape
    return (f"{h} x {w} height map at {1000 * config.sim.heightmap.resolution:g} mm, {config.env.rotations} "
            f"rotations, ch = {config.model.channels}")


def write_tables() -> Path:
    records = _records()
    missing = [e.name for e in experiments() if e.name not in records]
    text = ["# Results", "",
            "Generated by `python -m benchmarks.reporting.results_tables tables` from the records in "
            "`benchmarks/results/`; "
            f"do not edit by hand. Our rows: the CPU preset ({_preset_summary('cpu')}), {ITERATIONS} training "
            f"iterations per run, greedy evaluation over {RUNS} runs a case on seeds that "
            "training never sees. The paper's rows: its own figures (simulation, 224 x 224 at 2 mm, 18 rotations, "
            "ch = 32, about 2,000 iterations on a GPU).", ""]
    if missing:
        text += [f"Not yet recorded ({len(missing)} runs): " + ", ".join(missing) + ".", ""]
    earlier = _earlier_records()
    text += [*_table_one(records, earlier), *_table_two(records, earlier), *_table_three(records, earlier),
             *_rotation_diagnostic(records), *_ablation(records), *_learning_curves(records, earlier),
             *_table_five(), *_compute()]
    if FINDINGS.exists():
        text += ["## Where we fall short, and what the evidence says", "",
                 f"Hand-written, not generated: [{FINDINGS.name}]({FINDINGS.name}).", ""]
    DOCS.mkdir(exist_ok=True)
    path = DOCS / "results.md"
    path.write_text("\n".join(text).rstrip() + "\n")
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("tables", help="write docs/results.md and the ablation plots from the records")
    parser.parse_args()
    print("written", write_tables())


if __name__ == "__main__":
    main()
