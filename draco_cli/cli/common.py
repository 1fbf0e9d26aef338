"""Helpers shared by the command modules: one-line failures and progress bars."""
from __future__ import annotations

import sys
from contextlib import contextmanager
from typing import Iterator, NoReturn

import typer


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


# ---------------------------------------------------------------- argument checks
def same_file(a, b) -> bool:
    """True when paths a and b name the same file (resolved, or hard/soft links to one)."""
    import os
    from pathlib import Path

    a, b = Path(a), Path(b)
    try:
        if a.resolve() == b.resolve():
            return True
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except (OSError, RuntimeError):
        return False


class InputFiles:
    """The files a run reads, for fast "is this output one of them?" tests."""

    def __init__(self, paths=()) -> None:
        import os
        from pathlib import Path

        self.by_path: dict = {}
        self.by_inode: dict = {}
        for p in paths:
            if p is None:
                continue
            p = Path(p)
            try:
                self.by_path.setdefault(p.resolve(), p)
                st = os.stat(p)
                self.by_inode.setdefault((st.st_dev, st.st_ino), p)
            except (OSError, RuntimeError):
                pass

    def find(self, path):
        """The input that ``path`` would overwrite, or None."""
        import os
        from pathlib import Path

        path = Path(path)
        try:
            hit = self.by_path.get(path.resolve())
            if hit is None and path.exists():
                st = os.stat(path)
                hit = self.by_inode.get((st.st_dev, st.st_ino))
        except (OSError, RuntimeError):
            return None
        return hit


def refuse_input(command: str, label: str, path, src) -> None:
    fail(command, f"{label} {path}: is also an input ({src}); writing it would destroy "
         "the input, choose another output")


def check_outputs(command: str, outputs, inputs=()) -> None:
    """Refuse, before anything is read or written, output files that cannot be right.

    outputs: (label, path) pairs (path None = not asked for), e.g. ("--out", Path);
    inputs: paths the run reads (or an InputFiles). Refused: an empty path, an
    output that is a folder, whose folder does not exist, that is one of the
    inputs, or that another output of the same run also names.
    """
    from pathlib import Path

    seen: list[tuple[str, Path]] = []
    inputs = inputs if isinstance(inputs, InputFiles) else InputFiles(inputs)
    for label, path in outputs:
        if path is None:
            continue
        text = str(path)
        path = Path(path)
        if text.strip() in ("", "."):   # Typer turns '' into Path('.')
            fail(command, f"{label}: empty path (or '.'); give a file name")
        if path.is_dir():
            fail(command, f"{label} {path}: is a folder; give a file name")
        parent = path.parent
        if not parent.is_dir():
            what = "is not a folder" if parent.exists() else "does not exist"
            fail(command, f"{label} {path}: cannot write: folder {parent} {what}")
        src = inputs.find(path)
        if src is not None:
            refuse_input(command, label, path, src)
        for other_label, other in seen:
            if same_file(path, other):
                fail(command, f"{other_label} {other} and {label} {path}: the same file; "
                     "give each output its own path")
        seen.append((label, path))


def check_range(command: str, name: str, value, minimum=None, maximum=None) -> None:
    """Refuse an integer option outside [minimum, maximum] with a one-line message."""
    if value is None:
        return
    if minimum is not None and value < minimum:
        fail(command, f"{name}: must be at least {minimum}, got {value}")
    if maximum is not None and value > maximum:
        fail(command, f"{name}: must be at most {maximum}, got {value}")


def model_input(model: str):
    """The model's file when --model names one (an input that no output may replace)."""
    from pathlib import Path

    p = Path(model)
    return [p, p.with_suffix(".json")] if p.suffix.lower() == ".onnx" else []


def intrinsics_input(intrinsics):
    """The intrinsics file when -K names one (not a preset)."""
    from pathlib import Path

    if intrinsics is None:
        return []
    p = Path(intrinsics)
    return [p] if p.is_file() else []
