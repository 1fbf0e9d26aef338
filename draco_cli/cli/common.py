"""Helpers shared by the command modules: one-line failures and progress bars."""
from __future__ import annotations

import sys
from contextlib import contextmanager
from typing import Iterator, NoReturn

import typer


FLIP_HELP = ("Average the maps with those of the mirrored photo (twice the network's work). "
             "Default: the model card's choice (test_time.flip, made on val).")


def fail(command: str, message: str, code: int = 2) -> NoReturn:
    """Print ``draco <command>: error: <message>`` on one line and exit."""
    print(f"draco {command}: error: {' '.join(str(message).split())}", file=sys.stderr)
    raise typer.Exit(code)


@contextmanager
def progress(description: str, unit: str) -> Iterator:
    """A rich progress bar on stderr; yields update(done, total).

    The bar appears at the first update, so that errors found while
    preparing the work are not preceded by an empty bar.
    """
    from rich.console import Console
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn,
                               TimeElapsedColumn, TimeRemainingColumn)

    columns = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
               TextColumn(unit), TextColumn("{task.fields[rate]}"),
               TimeElapsedColumn(), TimeRemainingColumn()]
    bar = Progress(*columns, console=Console(stderr=True))
    task = bar.add_task(description, total=None, rate="")
    started = False

    def update(done: int, total: int) -> None:
        nonlocal started
        if not started:
            bar.start()
            started = True
        elapsed = bar.tasks[0].elapsed or 0.0
        rate = f"{done / elapsed:.0f} {unit}/s" if elapsed > 0 and done else ""
        bar.update(task, completed=done, total=total, rate=rate)

    try:
        yield update
    finally:
        if started:
            bar.stop()


class _Silent:
    def __enter__(self):
        return lambda done, total: None

    def __exit__(self, *exc):
        return False


def maybe_progress(enabled: bool, description: str, unit: str):
    """progress(...) when enabled, else a context yielding a no-op update."""
    return progress(description, unit) if enabled else _Silent()
