"""What every training run shares: iterate, log each iteration as a JSONL row, checkpoint, stop on Ctrl-C."""

from __future__ import annotations

import json
import signal
from collections.abc import Callable
from pathlib import Path
from typing import Any

LOG_NAME = "log.jsonl"


class IterativeRun:
    """Base of the trainers: ``run`` calls ``step`` until ``iterations``, saving every ``checkpoint_every``.

    A subclass sets ``run_dir`` and ``iteration``, says ``checkpoint_every`` (from its configuration), and
    implements ``step`` (one iteration, returning its JSON-able log row with an ``"iteration"`` key) and ``save``.
    """

    run_dir: Path
    iteration: int = 0

    @property
    def checkpoint_every(self) -> int:
        """Iterations between two checkpoints."""
        raise NotImplementedError
    _stop_requested: bool = False

    def step(self) -> dict[str, Any]:
        """One iteration; returns its log row."""
        raise NotImplementedError

    def save(self) -> Path:
        """Write a checkpoint of everything needed to continue exactly."""
        raise NotImplementedError

    def prepare(self) -> None:
        """Called once before the first iteration of ``run``."""

    def scalars(self, row: dict[str, Any]) -> dict[str, float]:
        """The TensorBoard scalars of one iteration's log row."""
        raise NotImplementedError

    def summary(self, row: dict[str, Any]) -> str:
        """The progress bar's text after one iteration."""
        raise NotImplementedError

    def run(self, iterations: int, on_iteration: Callable[[dict[str, Any]], None] | None = None) -> None:
        """Train until ``iterations`` in total, checkpointing every ``checkpoint_every`` and on Ctrl-C."""
        self.prepare()
        previous_handler = signal.signal(signal.SIGINT, self._request_stop)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        log = (self.run_dir / LOG_NAME).open("a")
        try:
            while self.iteration < iterations and not self._stop_requested:
                row = self.step()
                log.write(json.dumps(row) + "\n")
                if on_iteration is not None:
                    on_iteration(row)
                if self.iteration % self.checkpoint_every == 0:
                    log.flush()
                    self.save()
            log.flush()
            self.save()
        finally:
            log.close()
            signal.signal(signal.SIGINT, previous_handler)

    @property
    def interrupted(self) -> bool:
        """Whether the last run stopped on Ctrl-C."""
        return self._stop_requested

    def _request_stop(self, signum: int, frame: Any) -> None:
        if self._stop_requested:  # a second Ctrl-C stops at once
            raise KeyboardInterrupt
        self._stop_requested = True


def truncate_log(path: Path, iterations: int) -> None:
    """Keep the log rows of the iterations before ``iterations`` (a crash may have logged past the checkpoint)."""
    if not path.exists():
        return
    rows = [line for line in path.read_text().splitlines() if line.strip()]
    kept = [line for line in rows if json.loads(line)["iteration"] < iterations]
    path.write_text("".join(line + "\n" for line in kept))


def train_with_progress(trainer: IterativeRun, iterations: int, out: Path) -> None:
    """``trainer.run`` to ``iterations`` with a progress bar (it/s, ETA, the trainer's ``summary`` of each row) and
    TensorBoard scalars (its ``scalars`` of each row) in ``out/tensorboard``."""
    from torch.utils.tensorboard import SummaryWriter

    from romannet.progress import ProgressBar

    writer = SummaryWriter(str(out / "tensorboard"))
    with ProgressBar("training", iterations, completed=trainer.iteration, summary=True) as bar:

        def on_iteration(row: dict[str, Any]) -> None:
            step = row["iteration"]
            for key, value in trainer.scalars(row).items():
                writer.add_scalar(key, value, step)
            bar.update(step + 1, trainer.summary(row))

        try:
            trainer.run(iterations, on_iteration)
        finally:
            writer.close()
