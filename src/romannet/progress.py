"""The progress display of every command, on stderr: a bar with the rate and the time left on a terminal, plain
lines elsewhere (nohup, a batch scheduler's log), nothing when quiet; and a status line for a long set-up."""

from __future__ import annotations

import sys
import threading
import time

#: How a rate is shown, by the time unit it is given per: the factor from per-second, and the decimals.
_PER = {"s": (1.0, 2), "min": (60.0, 1)}
#: Off a terminal, a line after this many seconds without one, and at least this many lines over the work.
PLAIN_EVERY_S = 30.0
PLAIN_LINES = 20


class ProgressBar:
    """``title``, a bar, done / ``total``, the rate since it started (in ``unit`` per ``per``: "s" or "min"), the
    time remaining and, with ``summary``, a text the work updates (the trainer's); it starts from ``completed``
    done (a resumed run). On stderr, nothing at all when ``quiet``. A context manager: ``update()`` counts one
    more done, ``update(n, text)`` sets the count and the summary.

    ``plain`` (default: when stderr is not a terminal, where a bar would be drawn once, at the end) prints a line
    instead: at the start, every ``every`` items (default: a twentieth of the total) or ``PLAIN_EVERY_S`` seconds,
    whichever comes first, and at the end, each with done / total, the rate, the time left and the summary."""

    def __init__(self, title: str, total: int, completed: int = 0, unit: str = "it", per: str = "s",
                 quiet: bool = False, summary: bool = False, plain: bool | None = None,
                 every: int | None = None) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        console = Console(stderr=True)
        self.plain = (not console.is_terminal if plain is None else plain) and not quiet
        columns = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                   TextColumn("{task.fields[rate]}"), TimeRemainingColumn()]
        if summary:
            columns.append(TextColumn("{task.fields[summary]}"))
        self.progress = Progress(*columns, console=console, disable=quiet or self.plain)
        self.title, self.total, self.first, self.done = title, total, completed, completed
        self.unit, self.per, (self.scale, self.decimals) = unit, per, _PER[per]
        self.every = every or max(1, total // PLAIN_LINES)
        self.rate, self.text = "", ""

    def __enter__(self) -> ProgressBar:
        self.progress.start()
        self.task = self.progress.add_task(self.title, total=self.total, completed=self.first, rate="", summary="")
        self.started = time.perf_counter()
        self._line(self.started)
        return self

    def update(self, completed: int | None = None, summary: str | None = None) -> None:
        """``completed`` done so far (None: one more than before), and the summary text (None: as it was)."""
        self.done = self.done + 1 if completed is None else completed
        now = time.perf_counter()
        speed = (self.done - self.first) / max(now - self.started, 1e-9) * self.scale
        self.rate = f"{speed:.{self.decimals}f} {self.unit}/{self.per}"
        self.text = self.text if summary is None else summary
        fields = {} if summary is None else {"summary": summary}
        self.progress.update(self.task, completed=self.done, rate=self.rate, **fields)
        if self.done - self.lined >= self.every or now - self.lined_at >= PLAIN_EVERY_S:
            self._line(now)

    def __exit__(self, *exc: object) -> None:
        self.progress.stop()
        if self.done != self.lined:
            self._line(time.perf_counter())

    def _line(self, now: float) -> None:
        """One plain line of where the work stands (off a terminal only)."""
        self.lined, self.lined_at = self.done, now
        if not self.plain:
            return
        parts = [f"{self.title}: {self.done}/{self.total}"]
        if self.done > self.first:
            parts.append(self.rate)
            left = (self.total - self.done) / (self.done - self.first) * (now - self.started)
            parts.append(f"{_duration(left)} left" if self.done < self.total else f"in {_duration(now - self.started)}")
        if self.text:
            parts.append(self.text)
        print("  ".join(parts), file=sys.stderr, flush=True)


class Status:
    """A set-up without a count (dropping many blocks, replaying a trial), shown once it has taken ``after_s``
    seconds: on a terminal a spinner with ``text`` while it runs; elsewhere a line "text ..." then; and, when it ends
    well, a line with the time it took. A short one shows nothing, and one that fails adds no line to its error."""

    def __init__(self, text: str, quiet: bool = False, after_s: float = 1.0) -> None:
        from rich.console import Console

        self.text, self.quiet, self.after_s = text, quiet, after_s
        self.console = Console(stderr=True)

    def __enter__(self) -> Status:
        self.started = time.perf_counter()
        if self.quiet:
            return self
        if self.console.is_terminal:
            self.spinner = self.console.status(self.text)
            self.spinner.start()
        else:
            self.timer = threading.Timer(self.after_s, print, (f"{self.text} ...",), {"file": sys.stderr,
                                                                                      "flush": True})
            self.timer.daemon = True
            self.timer.start()
        return self

    def __exit__(self, *exc: object) -> None:
        if self.quiet:
            return
        if self.console.is_terminal:
            self.spinner.stop()
        else:
            self.timer.cancel()
        took = time.perf_counter() - self.started
        if exc[0] is None and took >= self.after_s:
            print(f"{self.text}: done in {_duration(took)}", file=sys.stderr, flush=True)


def _duration(seconds: float) -> str:
    """Seconds as "42s", "3m05s" or "2h07m"."""
    seconds = max(0, round(seconds))
    if seconds < 60:
        return f"{seconds}s"
    if seconds < 3600:
        return f"{seconds // 60}m{seconds % 60:02d}s"
    return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"
