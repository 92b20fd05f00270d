import json

import pytest
from trial_records import act, picks, trial

from romannet.errors import RomannetError
from romannet.evaluation.metrics import (
    action_efficiency,
    completion_rate,
    format_table,
    mean_reward,
    pick_success_rate,
    success_rate,
    summarise,
)

# --- completion rate ---


def test_completion_rate_counts_done_trials_over_all_trials():
    records = [
        trial(picks(2, 0)),
        trial(picks(0, 10), done=False, cutoff=True, run=1),
        trial(picks(1, 0), run=2),
        trial(picks(1, 5), done=False, step_cap=True, run=3),
    ]
    assert completion_rate(records) == pytest.approx(2 / 4)
    assert completion_rate(records[:1]) == 1.0
    assert completion_rate(records[1:2]) == 0.0


def test_completion_rate_of_no_trials_is_refused():
    with pytest.raises(RomannetError, match="no trial"):
        completion_rate([])


# --- pick success ---


def test_pick_success_is_the_mean_of_per_trial_ratios():
    # trial 1: 1/2 picks succeed; trial 2: 3/3 -> mean (0.5 + 1) / 2, not the pooled 4/5
    records = [trial(picks(1, 1)), trial(picks(3, 0), run=1)]
    assert pick_success_rate(records) == pytest.approx(0.75)


def test_pick_success_counts_only_pick_actions():
    actions = [act("push", False), act("push", True), *picks(1, 3), act("place", False)]
    assert pick_success_rate([trial(actions)]) == pytest.approx(0.25)


def test_trials_without_pick_attempts_are_left_out_of_pick_success():
    pushes_only = trial([act("push", True), act("push", False)], done=False, step_cap=True, run=1)
    records = [trial(picks(1, 1)), pushes_only]
    assert pick_success_rate(records) == pytest.approx(0.5)
    assert pick_success_rate([pushes_only]) == 0.0
    assert pick_success_rate([trial([])]) == 0.0


def test_pick_success_includes_uncompleted_trials():
    records = [trial(picks(2, 0)), trial(picks(0, 10), done=False, cutoff=True, run=1)]
    assert pick_success_rate(records) == pytest.approx(0.5)


# --- action efficiency ---


def test_action_efficiency_is_ideal_over_taken_for_completed_trials():
    records = [trial(picks(2, 2), ideal=2), trial(picks(2, 0), ideal=2, run=1)]
    assert action_efficiency(records) == pytest.approx((2 / 4 + 2 / 2) / 2)


def test_a_cutoff_trial_is_not_completed_and_excluded_from_action_efficiency():
    completed = trial(picks(2, 1), ideal=2)
    cut_off = trial(picks(0, 10), done=False, cutoff=True, ideal=2, run=1)
    assert completion_rate([completed, cut_off]) == 0.5
    assert action_efficiency([completed, cut_off]) == pytest.approx(2 / 3)
    assert action_efficiency([cut_off]) == 0.0


def test_action_efficiency_is_zero_when_no_trial_completed():
    capped = trial(picks(1, 4), done=False, step_cap=True)
    assert action_efficiency([capped]) == 0.0
    assert action_efficiency([]) == 0.0


def test_action_efficiency_is_capped_at_one():
    # one push that cleared two objects and one pick: 2 actions for an ideal of 3
    beat_the_ideal = trial([act("push", True), act("pick", True)], ideal=3)
    assert action_efficiency([beat_the_ideal]) == 1.0
    assert action_efficiency([beat_the_ideal, trial(picks(3, 3), ideal=3, run=1)]) == pytest.approx((1 + 0.5) / 2)


def test_every_primitive_counts_as_an_action():
    # stacking to height 3: ideal 2 (3 - 1) = 4; a push, two failed picks and 4 good pick/place actions
    actions = [act("push"), *picks(0, 2), act("pick"), act("place"), act("pick"), act("place")]
    assert action_efficiency([trial(actions, ideal=4, task="stack", case="stack-3")]) == pytest.approx(4 / 7)


def test_a_completed_trial_without_actions_scores_one():
    assert action_efficiency([trial([], ideal=4)]) == 1.0


def test_each_trial_uses_its_own_ideal_not_the_last_cases():
    # regression test for SPOT's bug: its evaluation divided by the last preset's object count for all trials
    four = trial(picks(4, 4), ideal=4, case="arrangement-00")  # 4 objects, 8 actions -> 0.5
    six = trial(picks(6, 2), ideal=6, case="arrangement-05")  # 6 objects, 8 actions -> 0.75
    expected = (4 / 8 + 6 / 8) / 2
    assert action_efficiency([four, six]) == pytest.approx(expected)
    assert action_efficiency([four, six]) != pytest.approx((6 / 8 + 6 / 8) / 2)  # SPOT's number
    summary = summarise([four, six], "clutter", "pac")
    assert summary["action_efficiency"] == pytest.approx(expected)
    assert [case["action_efficiency"] for case in summary["cases"]] == pytest.approx([0.5, 0.75])


# --- summary ---


def test_summarise_has_exactly_the_listed_keys_and_types():
    records = [trial(picks(2, 0)), trial(picks(0, 10), done=False, cutoff=True, run=1)]
    summary = summarise(records, "clutter", "pac")
    assert list(summary) == [
        "task",
        "policy",
        "runs",
        "completion_rate",
        "pick_success_rate",
        "action_efficiency",
        "cases_fully_completed",
        "cases",
    ]
    assert [list(case) for case in summary["cases"]] == [
        ["case", "runs", "completion_rate", "pick_success_rate", "action_efficiency"]
    ]
    assert summary["task"] == "clutter" and summary["policy"] == "pac" and summary["runs"] == 2
    for key in ("completion_rate", "pick_success_rate", "action_efficiency"):
        assert type(summary[key]) is float and 0.0 <= summary[key] <= 1.0
    assert json.loads(json.dumps(summary)) == summary


def test_summarise_pools_overall_numbers_and_lists_cases_in_first_appearance_order():
    records = [
        trial(picks(1, 1), ideal=1, case="b", run=0),  # efficiency 1/2, picks 1/2
        trial(picks(1, 0), ideal=1, case="a", run=0),  # efficiency 1, picks 1
        trial(picks(1, 3), ideal=1, case="b", run=1),  # efficiency 1/4, picks 1/4
        trial(picks(0, 10), done=False, cutoff=True, ideal=1, case="b", run=2),  # picks 0
    ]
    summary = summarise(records, "clutter", "pac")
    assert summary["runs"] == 4
    assert summary["completion_rate"] == pytest.approx(3 / 4)
    assert summary["pick_success_rate"] == pytest.approx((0.5 + 1 + 0.25 + 0) / 4)
    assert summary["action_efficiency"] == pytest.approx((0.5 + 1 + 0.25) / 3)  # pooled, not a mean of cases
    assert [case["case"] for case in summary["cases"]] == ["b", "a"]
    b, a = summary["cases"]
    assert (b["runs"], a["runs"]) == (3, 1)
    assert b["completion_rate"] == pytest.approx(2 / 3) and a["completion_rate"] == 1.0
    assert b["pick_success_rate"] == pytest.approx((0.5 + 0.25 + 0) / 3)
    assert b["action_efficiency"] == pytest.approx((0.5 + 0.25) / 2)
    assert summary["cases_fully_completed"] == "1/2"


def test_cases_fully_completed_counts_cases_all_of_whose_runs_completed():
    records = [trial(picks(1, 0), case=f"case-{i}", run=r) for i in range(11) for r in range(3)]
    records[-1] = trial(picks(0, 10), done=False, cutoff=True, case="case-10", run=2)
    assert summarise(records, "clutter", "pac")["cases_fully_completed"] == "10/11"
    none_done = [trial(picks(0, 10), done=False, cutoff=True, case=f"c{i}") for i in range(2)]
    assert summarise(none_done, "clutter", "pac")["cases_fully_completed"] == "0/2"


def test_summarise_refuses_mixed_evaluations_duplicates_and_nothing():
    with pytest.raises(RomannetError, match="no trial records"):
        summarise([], "clutter", "pac")
    with pytest.raises(RomannetError, match="'stack' trial"):
        summarise([trial(picks(1, 0), task="stack")], "clutter", "pac")
    with pytest.raises(RomannetError, match="policy 'vpg'"):
        summarise([trial(picks(1, 0), policy="vpg")], "clutter", "pac")
    with pytest.raises(RomannetError, match="run 0 twice"):
        summarise([trial(picks(1, 0)), trial(picks(1, 0))], "clutter", "pac")


def test_format_table_has_a_row_per_case_an_all_row_and_the_fully_completed_line():
    records = [
        trial(picks(1, 1), ideal=1, case="clutter-10", run=0),
        trial(picks(0, 10), done=False, cutoff=True, case="clutter-10", run=1),
        trial(picks(1, 0), ideal=1, case="clutter-20", run=0),
    ]
    table = format_table(summarise(records, "clutter", "pac"))
    assert isinstance(table, str)
    lines = table.splitlines()
    header = next(line for line in lines if line.startswith("case"))
    for column in ("runs", "completion %", "pick success %", "action efficiency %"):
        assert column in header
    named = ("clutter-10", "clutter-20", "all")
    rows = {line.split()[0]: line.split()[1:] for line in lines if line.split()[0] in named}
    assert rows["clutter-10"] == ["2", "50.0", "25.0", "50.0"]
    assert rows["clutter-20"] == ["1", "100.0", "100.0", "100.0"]
    assert rows["all"] == ["3", "66.7", "50.0", "75.0"]
    assert lines[-1] == "cases fully completed: 1/2"


def test_format_table_refuses_something_that_is_not_a_summary():
    with pytest.raises(RomannetError, match="missing key"):
        format_table({"task": "clutter"})


# --- partial credit (Ravens) ---


def test_mean_reward_and_success_rate_use_each_trials_final_total():
    records = [trial([act("pick", progress=0.0), act("place", progress=1.0)]),
               trial([act("place", progress=0.5), act("pick", progress=0.5)], done=False, cutoff=True, run=1),
               trial([act("place", progress=0.995)], run=2)]
    assert mean_reward(records) == pytest.approx((1.0 + 0.5 + 0.995) / 3)
    assert success_rate(records) == pytest.approx(2 / 3)
    with pytest.raises(RomannetError, match="no trial records"):
        mean_reward([])


def test_only_partial_credit_summaries_carry_mean_reward_and_success_rate():
    records = [trial([act("place", progress=0.5)])]
    assert "mean_reward" not in summarise(records, "clutter", "pac")
    summary = summarise(records, "clutter", "pac", partial_credit=True)
    assert summary["mean_reward"] == 0.5 and summary["success_rate"] == 0.0
    assert summary["cases"][0]["success_rate"] == 0.0
    assert "mean reward: 0.500  success: 0.0%" in format_table(summary)
