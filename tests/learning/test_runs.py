import json

import pytest

from romannet.errors import RomannetError
from romannet.learning.runs import LOG_NAME, IterativeRun, truncate_log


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
