"""What every training run shares: iterate, log each iteration as a JSONL row, checkpoint, stop on Ctrl-C or at a
time limit; and the files that make a folder a run folder.

The log is written a row at a time, each row flushed as it ends, so a crash (kill -9, a power cut) loses at most
the iterations since the last checkpoint, which ``--resume`` runs again exactly; their rows, and a last row cut
off mid-write, are dropped from the log when it resumes.

A time limit (``train-demos --minutes``) caps a run's training time, its wall seconds summed over the parts it
was resumed in, as far as its latest checkpoint: the run stops after the iteration at which that time passes the
limit and checkpoints there, and the checkpoint says so (``time_state``; ``run_time`` reads it back). The seconds
of a part after its last checkpoint are not counted: a resume runs those iterations again.
"""

from __future__ import annotations

import json
import signal
import time
from collections.abc import Callable
from contextlib import suppress
from pathlib import Path
from typing import Any

from romannet.errors import RomannetError
from romannet.files import os_problem, whole_lines, write_text_atomically
from romannet.learning.checkpoint import load_checkpoint

LOG_NAME = "log.jsonl"
#: The rows of the periodic evaluations (``romannet train --eval-every``), one per evaluation with its iteration.
EVALUATIONS_NAME = "evaluations.jsonl"
#: What a run writes into its folder (``--overwrite`` removes them before a fresh run).
RUN_FILES = ("config.json", LOG_NAME, EVALUATIONS_NAME, "checkpoints", "tensorboard")


class IterativeRun:
    """Base of the trainers: ``run`` calls ``step`` until ``iterations``, saving every ``checkpoint_every``.

    A subclass sets ``run_dir`` and ``iteration``, says ``checkpoint_every`` (from its configuration), and
    implements ``step`` (one iteration, returning its JSON-able log row with an ``"iteration"`` key) and ``save``.
    """

    run_dir: Path
    iteration: int = 0
    #: Wall seconds of training (the iterations, their log rows and checkpoints) up to ``iteration``, summed over
    #: the parts the run was resumed in; a subclass keeps it in its checkpoints (``time_state``, ``restore_time``).
    training_s: float = 0.0
    #: Whether the last ``run`` stopped at its time limit, before its iterations.
    timed_out: bool = False
    _stop_requested: bool = False

    @property
    def checkpoint_every(self) -> int:
        """Iterations between two checkpoints."""
        raise NotImplementedError

    @property
    def keep_at(self) -> tuple[int, ...]:
        """Iterations whose checkpoints are saved when reached and kept (none by default)."""
        return ()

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

    def time_state(self) -> dict[str, Any]:
        """What a checkpoint's state keeps of the run's time: ``training_s`` and ``timed_out``."""
        return {"training_s": self.training_s, "timed_out": self.timed_out}

    def restore_time(self, state: dict[str, Any]) -> None:
        """The training time from a checkpoint's state (0 s for one saved before runs kept it)."""
        self.training_s = float(state.get("training_s", 0.0))

    def run(self, iterations: int, on_iteration: Callable[[dict[str, Any]], None] | None = None,
            time_limit_s: float | None = None) -> None:
        """Train until ``iterations`` in total, checkpointing every ``checkpoint_every`` and on Ctrl-C; with
        ``time_limit_s`` (seconds of ``training_s``), stop after the iteration that reaches it, checkpointed with
        ``timed_out`` set."""
        self.prepare()
        previous_handler = signal.signal(signal.SIGINT, self._request_stop)
        path = self.run_dir / LOG_NAME
        try:
            self.run_dir.mkdir(parents=True, exist_ok=True)
            log = path.open("a", buffering=1)  # line-buffered: each row reaches the file as it ends
        except OSError as exc:
            signal.signal(signal.SIGINT, previous_handler)
            raise RomannetError(f"cannot write the training log {path}: {os_problem(exc)}") from None
        started, before = time.monotonic(), self.training_s
        self.timed_out = False
        try:
            while self.iteration < iterations and not self._stop_requested:
                if time_limit_s is not None and self.training_s >= time_limit_s:
                    self.timed_out = True
                    break
                row = self.step()
                try:
                    log.write(json.dumps(row) + "\n")
                except OSError as exc:
                    raise RomannetError(f"cannot write the training log {path}: {os_problem(exc)} (the last "
                                        "checkpoint is kept: --resume continues from it)") from None
                if on_iteration is not None:
                    on_iteration(row)
                self.training_s = before + time.monotonic() - started
                if self.iteration % self.checkpoint_every == 0 or self.iteration in self.keep_at:
                    self.save()
            self.save()
        finally:
            with suppress(OSError):  # what the log lost, --resume runs again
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


def run_time(run_dir: Path) -> tuple[float, bool]:
    """A run's training seconds up to its latest checkpoint, and whether it stopped there at its time limit (0.0
    and False for a run whose checkpoints keep no time: a trial-and-error run, or one saved before they did)."""
    state = load_checkpoint(run_dir).state
    return float(state.get("training_s", 0.0)), bool(state.get("timed_out", False))


def truncate_log(path: Path, iterations: int) -> None:
    """Keep the log rows of the iterations before ``iterations`` (a crash may have logged past the checkpoint, and
    cut its last row off mid-write: that row is dropped, by ``whole_lines``). The log is replaced atomically."""
    if not path.exists():
        return
    rows = [line for line in whole_lines(path.read_text()).splitlines() if line.strip()]
    kept = []
    for number, line in enumerate(rows, start=1):
        try:
            iteration = json.loads(line)["iteration"]
        except (ValueError, KeyError, TypeError):
            raise RomannetError(f"{path}, line {number}: not a log row of this run (a whole line that is not "
                                "JSON with an 'iteration')") from None
        if iteration < iterations:
            kept.append(line)
    write_text_atomically(path, "".join(line + "\n" for line in kept))


def train_with_progress(trainer: IterativeRun, iterations: int, out: Path,
                        evaluation: tuple[int, Callable[[], dict[str, float]]] | None = None,
                        hparams: dict[str, bool | int | float | str] | None = None,
                        time_limit_s: float | None = None) -> None:
    """``trainer.run`` to ``iterations`` with a progress bar (it/s, ETA, the trainer's ``summary`` of each row) and
    TensorBoard scalars (its ``scalars`` of each row, and per trial, where rows mark a trial's end) in
    ``out/tensorboard``.

    ``evaluation`` (every N, evaluate): after every N-th iteration, ``evaluate()``'s metrics go to evaluations.jsonl
    (with the iteration) and to TensorBoard as ``eval/...``; the caller builds it (the evaluation layer sits above
    this one). ``hparams``: the run's settings, for TensorBoard's hyperparameter view. ``time_limit_s``: the run's
    time limit in seconds of training (``IterativeRun.run``), None for none.
    """
    from torch.utils.tensorboard import SummaryWriter

    from romannet.progress import ProgressBar

    evaluations = out / EVALUATIONS_NAME
    truncate_log(evaluations, trainer.iteration + 1)  # evaluations past the checkpoint run again on a resume
    trial_start = _trial_starts(out / LOG_NAME)
    writer = SummaryWriter(str(out / "tensorboard"))
    if hparams:
        _write_hparams(writer, hparams, evaluation is not None)
    with ProgressBar("training", iterations, completed=trainer.iteration, summary=True) as bar:

        def on_iteration(row: dict[str, Any]) -> None:
            step = row["iteration"]
            for key, value in trainer.scalars(row).items():
                writer.add_scalar(key, value, step)
            if "trial_end" in row:
                trial = trial_start.setdefault(row["trial"], step)
                if row["trial_end"]:
                    writer.add_scalar("trial/actions", step - trial + 1, row["trial"])
                    writer.add_scalar("trial/completed", float(row["done"]), row["trial"])
            if evaluation is not None and trainer.iteration % evaluation[0] == 0:
                metrics = evaluation[1]()
                _append_row(evaluations, {"iteration": trainer.iteration, **metrics})
                for key, value in metrics.items():
                    writer.add_scalar(f"eval/{key}", value, trainer.iteration)
            bar.update(step + 1, trainer.summary(row))

        try:
            trainer.run(iterations, on_iteration, time_limit_s)
        finally:
            writer.close()


def _trial_starts(log: Path) -> dict[int, int]:
    """{trial: its first iteration} of the log's last trial, which a resumed run may continue mid-trial."""
    if not log.exists():
        return {}
    starts: dict[int, int] = {}
    for line in whole_lines(log.read_text()).splitlines():
        row = json.loads(line) if line.strip() else {}
        if "trial" in row:
            starts.setdefault(row["trial"], row["iteration"])
    last = max(starts, default=None)
    return {} if last is None else {last: starts[last]}


def _append_row(path: Path, row: dict[str, Any]) -> None:
    try:
        with path.open("a") as handle:
            handle.write(json.dumps(row) + "\n")
    except OSError as exc:
        raise RomannetError(f"cannot write {path}: {os_problem(exc)}") from None


def _write_hparams(writer: Any, hparams: dict[str, bool | int | float | str], evaluating: bool) -> None:
    """The settings into the run's own event file (``add_hparams`` would open another run folder), linked to the
    metrics the run logs."""
    from torch.utils.tensorboard.summary import hparams as hparams_summary

    metrics = ["eval/completion_rate", "eval/pick_success_rate", "eval/action_efficiency"] if evaluating else []
    metrics += ["trial/actions", "trial/completed"]
    for summary in hparams_summary(hparams, dict.fromkeys(metrics, 0.0)):
        writer.file_writer.add_summary(summary)
