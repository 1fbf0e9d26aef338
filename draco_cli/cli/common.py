"""Helpers shared by the command modules: one-line failures and progress bars."""
from __future__ import annotations

import sys
from contextlib import contextmanager
from typing import Iterator, NoReturn

import typer


FLIP_HELP = ("Average the maps with those of the mirrored photo (twice the network's work). "
             "Default: the model card's choice (test_time.flip, made on val).")
GRABCUT_HELP = ("Snap the mask to the photo's colours with GrabCut, seeded by the network's "
                "confident pixels. Default: the model card's choice (test_time.grabcut, made "
                "on val).")
ISOLATE_HELP = ("Predict the mask again on the photo with everything outside the first mask "
                "set to grey, so that structure behind the object does not join it (twice "
                "the network's work); a model trained for it (draco train --isolate) takes "
                "all its maps from that pass. Default: the model card's choice "
                "(test_time.isolate, made on val).")


def fail(command: str, message: str, code: int = 2) -> NoReturn:
    """Print ``draco <command>: error: <message>`` on one line and exit."""
    print(f"draco {command}: error: {' '.join(str(message).split())}", file=sys.stderr)
    raise typer.Exit(code)


LOG_EVERY_S = 30.0     # a line this often when stderr is a file (nohup, Slurm), not a bar


@contextmanager
def progress(description: str, unit: str) -> Iterator:
    """A rich progress bar on stderr; yields update(done, total, info="").

    The bar appears at the first update, so that errors found while
    preparing the work are not preceded by an empty bar. When stderr is not
    a terminal (a log file), rich would print nothing until the end: there a
    plain line is written every LOG_EVERY_S seconds and at the end instead.
    """
    if not sys.stderr.isatty():
        log = _LogLines(description, unit)
        yield log.update
        log.close()            # not after an error: its one line is the last word
        return
    from rich.console import Console
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn,
                               TimeElapsedColumn, TimeRemainingColumn)

    columns = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
               TextColumn(unit), TextColumn("{task.fields[rate]}"),
               TextColumn("{task.fields[info]}"), TimeElapsedColumn(), TimeRemainingColumn()]
    bar = Progress(*columns, console=Console(stderr=True))
    task = bar.add_task(description, total=None, rate="", info="")
    first = {}                  # the first update's (done, elapsed): the rate's start

    def update(done: int, total: int, info: str = "") -> None:
        if not first:
            bar.start()
        elapsed = bar.tasks[0].elapsed or 0.0
        # A resumed run starts past 0: its rate counts from there.
        r = _rate(done, elapsed, first.setdefault("base", (done, elapsed)), elapsed)
        bar.update(task, completed=done, total=total, rate=f"{r:.3g} {unit}/s" if r > 0 else "",
                   info=info)

    try:
        yield update
    finally:
        if first:
            bar.stop()


def _rate(done: int, now: float, base: tuple[int, float], elapsed: float) -> float:
    """Units per second since base = (done, time) of the first update; with nothing done
    since, over the elapsed time from the start (0 when there is none)."""
    if done > base[0] and now > base[1]:
        return (done - base[0]) / (now - base[1])
    return done / elapsed if elapsed > 0 else 0.0


def _duration(seconds: float) -> str:
    m, s = divmod(int(round(seconds)), 60)
    h, m = divmod(m, 60)
    return f"{h}:{m:02d}:{s:02d}"


class _LogLines:
    """Progress as lines for a log file: ``render car: 120/500 views (24 %), 3.1 views/s,
    0:00:39 elapsed, 0:02:02 left``, one each LOG_EVERY_S, and a last one."""

    def __init__(self, description: str, unit: str, clock=None):
        import time

        self.description, self.unit = description, unit
        self.clock = clock or time.monotonic
        self.start = self.clock()
        self.last_line = None          # when the last line was written
        self.state = None              # (done, total, info) of the last update
        self.written = None            # the state the last line showed
        self.base = None               # (done, time) of the first update: the rate's start

    def update(self, done: int, total: int, info: str = "") -> None:
        self.state = (done, total, info)
        now = self.clock()
        if self.base is None:          # a resumed run starts past 0: rate from here
            self.base = (done, now)
        # Nothing before LOG_EVERY_S: a short run (or a bad input found early) prints its
        # last line alone.
        if now - (self.last_line or self.start) >= LOG_EVERY_S or done == total:
            self._write(now)

    def _write(self, now: float) -> None:
        done, total, info = self.state
        elapsed = now - self.start
        parts = [f"{done}/{total} {self.unit}" + (f" ({100 * done / total:.0f} %)"
                                                  if total else "")]
        parts.append(f"{_duration(elapsed)} elapsed")
        rate = _rate(done, now, self.base, elapsed)
        if rate > 0:
            parts.insert(1, f"{rate:.3g} {self.unit}/s")
            if total and done < total:
                parts.append(f"{_duration((total - done) / rate)} left")
        if info:
            parts.append(info)
        print(f"{self.description}: " + ", ".join(parts), file=sys.stderr, flush=True)
        self.last_line = now
        self.written = self.state

    def close(self) -> None:
        """The last state, if the last line did not show it."""
        if self.state is not None and self.written != self.state:
            self._write(self.clock())


class _Silent:
    def __enter__(self):
        return lambda done, total, info="": None

    def __exit__(self, *exc):
        return False


def maybe_progress(enabled: bool, description: str, unit: str):
    """progress(...) when enabled, else a context yielding a no-op update."""
    return progress(description, unit) if enabled else _Silent()
