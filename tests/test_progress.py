from romannet.progress import ProgressBar


def test_the_bar_shows_the_count_the_rate_and_the_summary_on_stderr(capsys):
    with ProgressBar("training", 4, completed=1, summary=True) as bar:
        bar.update(2, "loss 0.5")
        bar.update()
        assert bar.progress.tasks[0].completed == 3 and bar.progress.tasks[0].fields["summary"] == "loss 0.5"
        assert bar.progress.tasks[0].fields["rate"].endswith(" it/s")
    captured = capsys.readouterr()
    assert captured.out == "" and "training" in captured.err and "3/4" in captured.err and "loss 0.5" in captured.err


def test_a_rate_per_minute_and_a_quiet_bar(capsys):
    with ProgressBar("clutter / oracle", 3, unit="trials", per="min") as bar:
        bar.update()
        rate = bar.progress.tasks[0].fields["rate"]
        assert rate.endswith(" trials/min") and len(rate.split()[0].split(".")[1]) == 1
    assert "1/3" in capsys.readouterr().err
    with ProgressBar("quiet", 2, quiet=True) as bar:
        bar.update()
    assert capsys.readouterr() == ("", "")
