import json
import time
from types import SimpleNamespace

import pytest

from romannet.errors import RomannetError
from romannet.learning.runs import LOG_NAME, IterativeRun, train_with_progress, truncate_log


class Counter(IterativeRun):
    """A run with nothing to learn: each iteration logs its number; a save records the iteration it was at."""

    checkpoint_every = 2

    def __init__(self, run_dir):
        self.run_dir, self.saves = run_dir, []

    def step(self):
        row = {"iteration": self.iteration}
        self.iteration += 1
        return row

    def save(self):
        self.saves.append(self.iteration)


def test_each_log_row_reaches_the_file_as_its_iteration_ends(tmp_path):
    run = Counter(tmp_path)
    seen = []
    run.run(3, lambda row: seen.append(len((tmp_path / LOG_NAME).read_text().splitlines())))
    assert seen == [1, 2, 3], "a crash loses no row of an iteration that ended"
    assert run.saves == [2, 3]


class Timed(Counter):
    """A Counter whose iterations take 10 s each on ``clock`` (a one-item list of seconds); a save records the
    iteration and the run's time."""

    def __init__(self, run_dir, clock):
        super().__init__(run_dir)
        self.clock = clock

    def step(self):
        self.clock[0] += 10.0
        return super().step()

    def save(self):
        self.saves.append((self.iteration, self.time_state()))


def test_a_time_limit_stops_after_the_iteration_that_reaches_it_and_a_resume_counts_the_time_before(
        tmp_path, monkeypatch):
    from romannet.learning import runs

    clock = [0.0]
    monkeypatch.setattr(runs, "time", SimpleNamespace(monotonic=lambda: clock[0]))
    run = Timed(tmp_path, clock)
    run.run(10, time_limit_s=25.0)
    assert run.iteration == 3 and run.timed_out, "30 s after the third iteration: the first past 25 s"
    assert run.saves == [(2, {"training_s": 20.0, "timed_out": False}), (3, {"training_s": 30.0, "timed_out": True})]
    resumed = Timed(tmp_path, clock)
    resumed.iteration = 3
    resumed.restore_time(run.saves[-1][1])
    resumed.run(10, time_limit_s=25.0)
    assert resumed.iteration == 3 and resumed.saves == [(3, {"training_s": 30.0, "timed_out": True})]
    resumed.run(10, time_limit_s=45.0)
    assert resumed.iteration == 5 and resumed.saves[-1] == (5, {"training_s": 50.0, "timed_out": True})
    resumed.run(10)
    assert resumed.iteration == 10 and not resumed.timed_out


def test_resuming_drops_the_rows_past_the_checkpoint_and_a_row_cut_off_mid_write(tmp_path):
    log = tmp_path / LOG_NAME
    rows = [json.dumps({"iteration": i}) for i in range(4)]
    log.write_text("\n".join(rows) + '\n{"iteration": 4, "lo')
    truncate_log(log, 3)
    assert log.read_text().splitlines() == rows[:3]
    assert [p.name for p in tmp_path.iterdir()] == [LOG_NAME], "replaced atomically, no temporary file left"
    log.write_text(rows[0] + "\nnot json\n")
    with pytest.raises(RomannetError, match=r"log.jsonl, line 2: not a log row"):
        truncate_log(log, 3)


#: The iteration each trial of ``Trials`` ends at: whether it completed.
TRIAL_ENDS = {2: True, 3: True, 5: False}


class Trials(Counter):
    """Trials of 3, 1 and 2 actions (the first two completed), as the trial-and-error trainer logs them."""

    def step(self):
        row = {"iteration": self.iteration, "trial": sum(i < self.iteration for i in TRIAL_ENDS),
               "trial_end": self.iteration in TRIAL_ENDS, "done": TRIAL_ENDS.get(self.iteration, False)}
        self.iteration += 1
        return row

    def scalars(self, row):
        return {}

    def summary(self, row):
        return ""


def trial_scalars(out, tag):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    accumulator = EventAccumulator(str(out / "tensorboard"))
    accumulator.Reload()
    return [(event.step, event.value) for event in accumulator.Scalars(tag)]


def test_each_trial_ending_in_the_log_gets_its_actions_and_outcome_in_tensorboard(tmp_path):
    train_with_progress(Trials(tmp_path / "whole"), 6, tmp_path / "whole")
    assert trial_scalars(tmp_path / "whole", "trial/actions") == [(0, 3), (1, 1), (2, 2)]
    assert trial_scalars(tmp_path / "whole", "trial/completed") == [(0, 1), (1, 1), (2, 0)]
    resumed = Trials(tmp_path / "resumed")
    train_with_progress(resumed, 5, tmp_path / "resumed")
    truncate_log(tmp_path / "resumed" / LOG_NAME, 5)
    # TensorBoard reads a folder's event files in the order of their names, which start with the second they were
    # made in and end with a per-process counter (".9" sorts after ".10"): a resume within the same second, which
    # only a test makes, could be read before the part it resumes.
    time.sleep(1.0 - time.time() % 1.0 + 0.01)
    train_with_progress(resumed, 6, tmp_path / "resumed")  # continues trial 2, begun before the resume
    assert trial_scalars(tmp_path / "resumed", "trial/actions")[-1] == (2, 2)
