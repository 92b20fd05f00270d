import time

import pytest

from romannet import progress
from romannet.progress import ProgressBar, Status


def test_the_bar_shows_the_count_the_rate_and_the_summary_on_stderr(capsys):
    with ProgressBar("training", 4, completed=1, summary=True, plain=False) as bar:
        bar.update(2, "loss 0.5")
        bar.update()
        assert bar.progress.tasks[0].completed == 3 and bar.progress.tasks[0].fields["summary"] == "loss 0.5"
        assert bar.progress.tasks[0].fields["rate"].endswith(" it/s")
    captured = capsys.readouterr()
    assert captured.out == "" and "training" in captured.err and "3/4" in captured.err and "loss 0.5" in captured.err


def test_a_rate_per_minute_and_a_quiet_bar(capsys):
    with ProgressBar("clutter / oracle", 3, unit="trials", per="min", plain=False) as bar:
        bar.update()
        rate = bar.progress.tasks[0].fields["rate"]
        assert rate.endswith(" trials/min") and len(rate.split()[0].split(".")[1]) == 1
    assert "1/3" in capsys.readouterr().err
    with ProgressBar("quiet", 2, quiet=True) as bar:
        bar.update()
    assert capsys.readouterr() == ("", "")


def test_off_a_terminal_plain_lines_come_every_n_items_and_at_the_end(capsys):
    assert ProgressBar("x", 10).plain, "capsys's stderr is no terminal"
    with ProgressBar("training", 10, completed=2, summary=True, every=3) as bar:
        for done in range(3, 10):
            bar.update(done, f"pick {done}0%")
    lines = capsys.readouterr().err.splitlines()
    assert [line.split()[1] for line in lines] == ["2/10", "5/10", "8/10", "9/10"], "the start, every 3, the stop"
    assert lines[0] == "training: 2/10"
    assert lines[1].endswith("left  pick 50%") and " it/s" in lines[1], "the rate, the time left, the summary"
    assert lines[-1].endswith("left  pick 90%")
    with ProgressBar("training", 2) as bar:
        bar.update()
        bar.update()
    assert capsys.readouterr().err.splitlines()[-1].split()[-2:] == ["in", "0s"], "the end says the time taken"


def test_off_a_terminal_a_line_comes_after_30_s_without_one(capsys, monkeypatch):
    with ProgressBar("clutter / oracle", 100, unit="trials", per="min") as bar:
        bar.update()
        monkeypatch.setattr(bar, "lined_at", bar.lined_at - progress.PLAIN_EVERY_S)
        bar.update()
        lines = capsys.readouterr().err.splitlines()
        assert [line.split()[3] for line in lines] == ["0/100", "2/100"] and "trials/min" in lines[1]


def test_a_long_set_up_shows_a_line_and_a_short_or_failed_one_none(capsys):
    with Status("dropping 50 blocks", after_s=0.05):
        time.sleep(0.3)
    assert capsys.readouterr().err.splitlines() == ["dropping 50 blocks ...", "dropping 50 blocks: done in 0s"]
    with Status("replaying the trial", after_s=5.0):
        pass
    with pytest.raises(RuntimeError), Status("replaying the trial", after_s=0.0):
        raise RuntimeError
    assert "done" not in capsys.readouterr().err
