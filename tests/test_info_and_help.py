import argparse
import json
from pathlib import Path

import pytest

from benchmarks.experiments.paper_results import EARLIER, PRETRAINED
from romannet.cli import TASK_NAMES, build_parser, main
from romannet.evaluation.pretrained import pretrained_root
from romannet.tasks import TASKS

RESULTS = Path(__file__).parent.parent / "benchmarks" / "results"


def subcommands() -> dict[str, argparse.ArgumentParser]:
    return next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)).choices


def test_every_option_of_every_command_says_its_default():
    missing = [f"{name} {action.option_strings[0]}" for name, parser in subcommands().items()
               for action in parser._actions
               if action.option_strings and not action.required and action.dest != "help"
               and "default" not in (action.help or "")]
    assert missing == []


def test_task_help_lists_every_task():
    assert tuple(TASKS) == TASK_NAMES
    task = next(a for a in subcommands()["train"]._actions if a.dest == "task")
    assert all(name in task.help for name in TASKS)


def test_tasks_lists_every_task_with_its_primitives_and_defaults(capsys):
    assert main(["tasks"]) == 0
    lines = {line.split()[0]: line for line in capsys.readouterr().out.splitlines()}
    assert list(lines) == list(TASKS)
    assert "push, pick, place" in lines["block-stacking"] and "goal_height=4" in lines["block-stacking"]
    assert "objects=10" in lines["clutter-removal"] and "preset ravens-cpu" in lines["sweeping-piles"]


def test_info_lists_the_shipped_policies_and_prints_a_card(capsys):
    assert main(["info"]) == 0
    assert capsys.readouterr().out.split() == [f"pretrained:{name}" for name in sorted(PRETRAINED)]
    assert main(["info", "pretrained:block-stacking"]) == 0
    out = capsys.readouterr().out
    card = json.loads((pretrained_root() / "block-stacking" / "card.json").read_text())
    goal = card["task"]["goal_height"]
    assert f"trained on block-stacking (goal_height {goal})" in out and "licence: MIT" in out
    assert card["training"]["command"] in out
    for case, metrics in card["metrics"].items():
        assert f"{case}: {metrics['runs']} trials, completion {100 * metrics['completion_rate']:.1f}%" in out


@pytest.mark.parametrize("name", sorted(PRETRAINED))
def test_each_shipped_card_holds_its_experiments_record(name):
    """The card's figures are its experiment's record, where the card says (a policy shipped before the tables were
    rerun keeps the record it was exported from, kept among the earlier ones)."""
    card = json.loads((pretrained_root() / name / "card.json").read_text())
    path = RESULTS.parent.parent / card["record"]
    assert path.name == f"paper-{card['experiment']}.json"
    record = json.loads(path.read_text())["results"]
    assert card["licence"] == "MIT"
    assert card["experiment"] == PRETRAINED[name] or EARLIER in path.parents
    assert card["training"]["command"] == record["train_command"]
    for evaluation, metrics in record["evaluations"].items():
        assert card["metrics"][evaluation]["completion_rate"] == metrics["completion_rate"]
        assert card["metrics"][evaluation]["action_efficiency"] == metrics["action_efficiency"]


def test_info_refuses_what_is_not_a_shipped_policy_in_one_line(capsys):
    assert main(["info", "block-stacking"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "give pretrained:NAME" in err[0]
