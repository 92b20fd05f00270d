import json
from dataclasses import replace

import numpy as np
import pytest
from trial_records import act, picks, trial

from romannet.config import load_config
from romannet.errors import RomannetError
from romannet.evaluation.records import ActionRecord, TrialRecord, finished_trials, read_trials, write_trials
from romannet.typed_config import as_dict, override


def test_a_done_trial_cannot_also_be_cut_off_or_capped():
    with pytest.raises(RomannetError, match="'done' and 'cutoff'"):
        trial(picks(1, 0), done=True, cutoff=True)
    with pytest.raises(RomannetError, match="'done' and 'step_cap'"):
        trial(picks(1, 0), done=True, step_cap=True)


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
            "split",
        }


def test_a_record_names_its_split_and_one_written_before_it_did_reads_as_none():
    record = sample_records()[0]
    data = record.to_json()
    assert data["split"] is None
    assert TrialRecord.from_json(data | {"split": "test"}).split == "test"
    del data["split"]  # a trial file written before records named their split
    assert TrialRecord.from_json(data) == record
    with pytest.raises(RomannetError, match="'split' must be one of train, test"):
        TrialRecord.from_json(data | {"split": "validation"})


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


def test_an_arrangements_evaluation_runs_its_cases_and_any_other_task_its_one_scene():
    from types import SimpleNamespace

    from romannet.evaluation.records import evaluation_cases

    task = SimpleNamespace(cases=[SimpleNamespace(name="a"), SimpleNamespace(name="b")])
    assert evaluation_cases("challenging-arrangements", task, None) == ["a", "b"]
    assert evaluation_cases("challenging-arrangements", task, "b") == ["b"]
    assert evaluation_cases("block-stacking", SimpleNamespace(), None) == [None]
    with pytest.raises(RomannetError, match="--case applies to challenging-arrangements only"):
        evaluation_cases("block-stacking", SimpleNamespace(), "b")
    with pytest.raises(RomannetError, match="no case 'c'"):
        evaluation_cases("challenging-arrangements", task, "c")


def test_a_resumed_evaluation_keeps_the_whole_trials_of_its_configuration_and_policy(tmp_path):
    from romannet.evaluation.records import finished_trials

    config = load_config("cpu", ["task.name=clutter-removal"])
    assert finished_trials(tmp_path, config, "pac", {1000}) == {}, "nothing written yet"
    records = sample_records()[:2]
    write_trials(tmp_path / "trials.jsonl", records)
    with (tmp_path / "trials.jsonl").open("a") as out:
        out.write('{"task": "clut')  # stopped while writing the third trial
    with pytest.raises(RomannetError, match="holds an evaluation of another configuration"):
        finished_trials(tmp_path, config, "pac", {1000, 1001})
    (tmp_path / "config.json").write_text(json.dumps(as_dict(config)))
    with pytest.raises(RomannetError, match="holds a trial of policy 'pac', seed 1001, not of this evaluation"):
        finished_trials(tmp_path, config, "pac", {1000})
    assert finished_trials(tmp_path, config, "pac", {1000, 1001}) == {1000: records[0], 1001: records[1]}
    assert len(finished_trials(tmp_path, config, "pac", {1000, 1001}, "test")) == 2, "records naming no split"
    write_trials(tmp_path / "trials.jsonl", [replace(sample_records()[2], split="test")])
    with pytest.raises(RomannetError, match="holds trials of the test split, not the train one"):
        finished_trials(tmp_path, config, "pac", {1000, 1001, 1002}, "train")
    assert len(finished_trials(tmp_path, config, "pac", {1000, 1001, 1002}, "test")) == 3
    assert (tmp_path / "trials.jsonl").read_text().endswith("}\n"), "the line cut off is dropped"


def test_resume_compares_the_configuration_not_the_provenance_beside_it(tmp_path):
    write_trials(tmp_path / "trials.jsonl", sample_records()[:1])
    record = sample_records()[0]
    config = load_config("cpu", [f"task.name={record.task}", "model.channels=4"])
    provenance = [{"command": "romannet evaluate ...", "date": "2026-01-01T00:00:00+00:00"}]
    saved = {**as_dict(config), "provenance": provenance}
    (tmp_path / "config.json").write_text(json.dumps(saved))
    kept = finished_trials(tmp_path, config, record.policy, {record.seed})
    assert list(kept) == [record.seed]
    with pytest.raises(RomannetError, match=r"another configuration \(model.channels=4 there, 8 here\)"):
        finished_trials(tmp_path, override(config, "model.channels=8"), record.policy, {record.seed})


def test_resume_reads_keys_a_saved_configuration_lacks_at_their_defaults(tmp_path):
    """An evaluation saved before an option existed resumes after it, unless the option is set otherwise now."""
    write_trials(tmp_path / "trials.jsonl", sample_records()[:1])
    record = sample_records()[0]
    config = load_config("cpu", [f"task.name={record.task}"])
    saved = as_dict(config)
    del saved["transporter"], saved["model"]["channels_last"]  # as an earlier version saved it
    (tmp_path / "config.json").write_text(json.dumps(saved))
    assert list(finished_trials(tmp_path, config, record.policy, {record.seed})) == [record.seed]
    changed = override(config, "transporter.crop_px=17")
    with pytest.raises(RomannetError, match=r"\(transporter.crop_px=\d+ there, 17 here\)"):
        finished_trials(tmp_path, changed, record.policy, {record.seed})
    (tmp_path / "config.json").write_text(json.dumps({**saved, "model": {"no_such_key": 1}}))
    with pytest.raises(RomannetError, match="another configuration"):
        finished_trials(tmp_path, config, record.policy, {record.seed})
