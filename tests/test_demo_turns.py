"""The place-turn diagnostic (benchmarks/diagnostics/demo_turns.py) on recorded demonstrations."""

import json

import pytest

from benchmarks.diagnostics import demo_turns
from romannet.cli import main
from romannet.learning.demos import DemoFolder


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """Six align-box-corner demonstrations: a box at a random yaw, put at the marker's corner by one pick and its
    place."""
    data = tmp_path_factory.mktemp("turns") / "demos"
    assert main(["demos", "--task", "align-box-corner", "--episodes", "6", "--out", str(data)]) == 0
    return DemoFolder.open(data)


def test_each_place_turns_the_box_the_lesser_way_round(folder):
    turns = demo_turns.place_turns(folder)
    assert len(turns) == 6 and all(len(episode) == 1 for episode in turns), "one pick and its place each"
    assert all(-180 <= turn < 180 and turn % 20 == 0 for episode in turns for turn in episode), "18 rotations"
    record = demo_turns.summary(folder, turns)
    assert record["beyond_quarter_turn"] == 0, "the box looks the same turned half a turn: at most 100 degrees"
    assert record["places"] == 6 and sum(record["histogram"].values()) == 6
    assert record["task"] == "align-box-corner" and record["rotations"] == 18


def test_the_first_episodes_only(folder):
    assert demo_turns.place_turns(folder, 2) == demo_turns.place_turns(folder)[:2]


def test_the_command_writes_its_record_and_refuses_a_folder_without_demonstrations(folder, tmp_path, monkeypatch):
    monkeypatch.setattr(demo_turns, "write", lambda name, results: tmp_path.joinpath(name).write_text(
        json.dumps(results)) and tmp_path / name)
    monkeypatch.setattr("sys.argv", ["demo_turns", "abc", str(folder.folder), "--episodes", "3"])
    demo_turns.main()
    assert json.loads((tmp_path / "demo-turns-abc").read_text())["episodes"] == 3
    monkeypatch.setattr("sys.argv", ["demo_turns", "none", str(tmp_path / "nothing")])
    with pytest.raises(SystemExit, match="holds no demonstrations"):
        demo_turns.main()
