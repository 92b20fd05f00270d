"""The progress display of every command: a bar on stderr with the rate and the time left, silent when quiet."""

from __future__ import annotations

import time

#: How a rate is shown, by the time unit it is given per: the factor from per-second, and the decimals.
_PER = {"s": (1.0, 2), "min": (60.0, 1)}


class ProgressBar:
    """``title``, a bar, done / ``total``, the rate since it started (in ``unit`` per ``per``: "s" or "min"), the
    time remaining and, with ``summary``, a text the work updates (the trainer's); it starts from ``completed``
    done (a resumed run). On stderr, nothing at all when ``quiet``. A context manager: ``update()`` counts one
    more done, ``update(n, text)`` sets the count and the summary."""

    def __init__(self, title: str, total: int, completed: int = 0, unit: str = "it", per: str = "s",
                 quiet: bool = False, summary: bool = False) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        columns = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                   TextColumn("{task.fields[rate]}"), TimeRemainingColumn()]
        if summary:
            columns.append(TextColumn("{task.fields[summary]}"))
        self.progress = Progress(*columns, console=Console(stderr=True), disable=quiet)
        self.title, self.total, self.first, self.done = title, total, completed, completed
        self.unit, self.per, (self.scale, self.decimals) = unit, per, _PER[per]

    def __enter__(self) -> ProgressBar:
        self.progress.start()
        self.task = self.progress.add_task(self.title, total=self.total, completed=self.first, rate="", summary="")
        self.started = time.perf_counter()
        return self

    def update(self, completed: int | None = None, summary: str | None = None) -> None:
        """``completed`` done so far (None: one more than before), and the summary text (None: as it was)."""
        self.done = self.done + 1 if completed is None else completed
        speed = (self.done - self.first) / max(time.perf_counter() - self.started, 1e-9) * self.scale
        fields = {} if summary is None else {"summary": summary}
        self.progress.update(self.task, completed=self.done, rate=f"{speed:.{self.decimals}f} {self.unit}/{self.per}",
                             **fields)

    def __exit__(self, *exc: object) -> None:
        self.progress.stop()
