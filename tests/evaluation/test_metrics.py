import json

import numpy as np
import pytest

from romannet.errors import RomannetError
from romannet.evaluation.metrics import (
    ActionRecord,
    TrialRecord,
    action_efficiency,
    completion_rate,
    format_table,
    mean_reward,
    pick_success_rate,
    read_trials,
    success_rate,
    summarise,
    whole_lines,
    write_trials,
)


def act(primitive: str = "pick", success: bool = True, progress: float = 0.5, **extra) -> ActionRecord:
    fields = {"rotation": 3, "row": 10, "col": 20, "x": 0.01, "y": -0.02, "theta": 0.5} | extra
    return ActionRecord(primitive=primitive, success=success, progress=progress, **fields)


def trial(
    actions: list[ActionRecord],
    done: bool = True,
    ideal: int = 2,
    case: str = "clutter-10",
    run: int = 0,
    cutoff: bool = False,
    step_cap: bool = False,
    task: str = "clutter",
    policy: str = "pac",
) -> TrialRecord:
    return TrialRecord(
        task=task,
        case=case,
        run=run,
        seed=1000 + run,
        policy=policy,
        ideal_actions=ideal,
        done=done,
        cutoff=cutoff,
        step_cap=step_cap,
        actions=actions,
        wall_time_s=1.5,
    )


def picks(successes: int, failures: int) -> list[ActionRecord]:
    return [act("pick", True)] * successes + [act("pick", False)] * failures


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


def test_a_done_trial_cannot_also_be_cut_off_or_capped():
    with pytest.raises(RomannetError, match="'done' and 'cutoff'"):
        trial(picks(1, 0), done=True, cutoff=True)
    with pytest.raises(RomannetError, match="'done' and 'step_cap'"):
        trial(picks(1, 0), done=True, step_cap=True)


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


# --- records and JSONL ---


def sample_records() -> list[TrialRecord]:
    return [
        trial([act("push", False, 0.0, explored=True), act("pick", True, 0.1)], ideal=10, run=0),
        trial(picks(0, 10), done=False, cutoff=True, ideal=4, case="arrangement-00", run=1),
        trial([], done=False, step_cap=True, ideal=6, task="stack", case="stack-4", run=2),
    ]


def test_jsonl_round_trip_gives_equal_records(tmp_path):
    path = tmp_path / "eval" / "trials.jsonl"
    records = sample_records()
    assert write_trials(path, records[:2]) == 2
    assert write_trials(path, records[2:]) == 1  # appends
    assert read_trials(path) == records
    assert len(path.read_text().splitlines()) == 3
    for line in path.read_text().splitlines():
        assert set(json.loads(line)) == {
            "task",
            "case",
            "run",
            "seed",
            "policy",
            "ideal_actions",
            "done",
            "cutoff",
            "step_cap",
            "actions",
            "wall_time_s",
        }


def test_to_json_from_json_round_trip_and_plain_types():
    record = trial([act("pick", np.bool_(True), np.float64(0.25), row=np.int64(7))])
    data = record.to_json()
    assert type(data["actions"][0]["row"]) is int and type(data["actions"][0]["success"]) is bool
    assert TrialRecord.from_json(json.loads(json.dumps(data))) == record
    assert ActionRecord.from_json(data["actions"][0]) == record.actions[0]


def test_appending_after_an_interrupted_write_keeps_new_records_whole(tmp_path):
    path = tmp_path / "trials.jsonl"
    records = sample_records()
    write_trials(path, records[:1])
    with path.open("a") as out:
        out.write('{"task": "clut')  # a write cut off mid-line
    write_trials(path, records[1:])
    lines = path.read_text().splitlines()
    assert [TrialRecord.from_json(json.loads(line)) for line in lines[2:]] == records[1:]
    with pytest.raises(RomannetError, match="line 2: not valid JSON"):
        read_trials(path)


def test_whole_lines_drops_a_line_cut_off_mid_write():
    assert whole_lines('{"a": 1}\n{"b": 2}\n{"c"') == '{"a": 1}\n{"b": 2}\n'
    assert whole_lines('{"a": 1}\n') == '{"a": 1}\n'
    assert whole_lines('{"a"') == ""
    assert whole_lines("") == ""


def test_read_trials_skips_blank_lines(tmp_path):
    path = tmp_path / "trials.jsonl"
    records = sample_records()
    path.write_text("\n".join(["", json.dumps(records[0].to_json()), "  ", json.dumps(records[1].to_json()), ""]))
    assert read_trials(path) == records[:2]


def write_lines(path, lines: list[str]) -> None:
    path.write_text("".join(line + "\n" for line in lines))


def test_a_malformed_line_is_refused_naming_file_and_line(tmp_path):
    path = tmp_path / "trials.jsonl"
    good = json.dumps(sample_records()[0].to_json())
    write_lines(path, [good, good[:-5]])
    with pytest.raises(RomannetError) as info:
        read_trials(path)
    message = str(info.value)
    assert str(path) in message and "line 2" in message and "not valid JSON" in message
    assert "\n" not in message
    write_lines(path, ["[1, 2]"])
    with pytest.raises(RomannetError, match="line 1: expected a JSON object"):
        read_trials(path)
    path.write_bytes(good.encode() + b"\n\xff\xfe\n")
    with pytest.raises(RomannetError, match="line 2: not UTF-8"):
        read_trials(path)


def test_an_unknown_key_is_refused_naming_line_and_key(tmp_path):
    path = tmp_path / "trials.jsonl"
    data = sample_records()[0].to_json()
    write_lines(path, [json.dumps(data), json.dumps(data | {"score": 1.0})])
    with pytest.raises(RomannetError, match=r"trials\.jsonl, line 2: unknown key 'score'"):
        read_trials(path)
    data["actions"][1]["reward"] = 0.5
    write_lines(path, [json.dumps(data)])
    with pytest.raises(RomannetError, match=r"line 1: actions\[1\]: unknown key 'reward'"):
        read_trials(path)
    with pytest.raises(RomannetError, match="unknown key 'reward'"):
        TrialRecord.from_json(data)


def test_a_missing_key_is_refused_naming_line_and_key(tmp_path):
    path = tmp_path / "trials.jsonl"
    data = sample_records()[0].to_json()
    del data["ideal_actions"]
    write_lines(path, [json.dumps(sample_records()[1].to_json()), json.dumps(data)])
    with pytest.raises(RomannetError, match="line 2: missing key 'ideal_actions'"):
        read_trials(path)
    action = sample_records()[0].to_json()["actions"][0]
    del action["explored"]  # strict: even a field with a default must be written
    with pytest.raises(RomannetError, match="missing key 'explored'"):
        ActionRecord.from_json(action)


def test_bad_values_are_refused_naming_line_and_field(tmp_path):
    path = tmp_path / "trials.jsonl"
    base = sample_records()[0].to_json()
    cases = [
        ({"run": 1.5}, "'run' must be an integer"),
        ({"done": 1}, "'done' must be true or false"),
        ({"ideal_actions": 0}, "'ideal_actions' must be >= 1"),
        ({"wall_time_s": -1.0}, "'wall_time_s' must be in"),
        ({"actions": {}}, "'actions' must be a list"),
        ({"done": True, "cutoff": True}, "'done' and 'cutoff'"),
    ]
    for change, message in cases:
        write_lines(path, [json.dumps(base | change)])
        with pytest.raises(RomannetError, match=f"line 1: {message}"):
            read_trials(path)
    action = base["actions"][0]
    for change, message in [
        ({"primitive": "grasp"}, "'primitive' must be one of"),
        ({"progress": 1.5}, r"'progress' must be in \[0, 1\]"),
        ({"x": float("nan")}, "'x' must be finite"),
        ({"row": -1}, "'row' must be >= 0"),
    ]:
        write_lines(path, [json.dumps(base | {"actions": [action | change]})])
        with pytest.raises(RomannetError, match=rf"line 1: actions\[0\]: {message}"):
            read_trials(path)


def test_a_missing_trial_file_is_refused(tmp_path):
    with pytest.raises(RomannetError, match="no such trial file"):
        read_trials(tmp_path / "absent.jsonl")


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
