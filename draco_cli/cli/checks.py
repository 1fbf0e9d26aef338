"""The one validation layer of the `draco` commands: argument checks run before any work.

Every check prints ``draco <command>: error: <option> ...: <what is wrong>`` on one
line and exits with code 2 (common.fail), before a file is read or written:
numbers (ranges, finiteness), seeds, thread counts, choices, input files
(present, a file and not a folder, of the right kind), output files (no empty
path, not a folder, in an existing folder, never one of the inputs, distinct
within a run) and run folders (not a file, writable).
"""
from __future__ import annotations

import math
import os
from pathlib import Path

from .common import fail

SEED_MAX = 2**32 - 1          # np.random.seed's range (training seeds numpy with it)


def check_number(command: str, name: str, value, *, minimum=None, maximum=None,
                 positive: bool = False) -> None:
    """Refuse a number option that is not finite, not > 0 (positive), or outside
    [minimum, maximum]; None (not given) passes."""
    if value is None:
        return
    if isinstance(value, float) and not math.isfinite(value):
        fail(command, f"{name}: must be a finite number, got {value}")
    if positive and not value > 0:
        fail(command, f"{name}: must be positive, got {value}")
    check_range(command, name, value, minimum, maximum)


def check_seed(command: str, value, name: str = "--seed", maximum: int | None = None) -> None:
    """A random seed: an integer from 0 (to ``maximum``, e.g. SEED_MAX, where given)."""
    check_range(command, name, value, 0, maximum)


def cpu_cores() -> int:
    """The CPU cores this process may run on (runtime.cpu_cores)."""
    from ..runtime import cpu_cores as cores

    return cores()


def check_threads(command: str, value, name: str = "--threads") -> None:
    """A thread count: 0 (every core) up to the cores this process may use."""
    if value is None:
        return
    cores = cpu_cores()
    if value < 0:
        fail(command, f"{name}: must be at least 0 (0 = all {cores} cores), got {value}")
    if value > cores:
        fail(command, f"{name}: at most {cores}, the CPU cores this process may use "
             f"(0 = all of them), got {value}")


def check_choice(command: str, name: str, value, choices) -> None:
    if value not in choices:
        fail(command, f"{name}: expected {', '.join(map(str, choices[:-1]))} or "
             f"{choices[-1]}, got {value!r}")


def check_input_file(command: str, name: str, path) -> Path | None:
    """An input file option: it must exist and be a file (not a folder)."""
    if path is None:
        return None
    path = Path(path)
    if str(path).strip() in ("", "."):
        fail(command, f"{name}: empty path; give a file")
    if path.is_dir():
        fail(command, f"{name} {path}: is a folder, not a file")
    if not path.is_file():
        fail(command, f"{name} {path}: file not found")
    return path


def check_run_folder(command: str, name: str, path) -> None:
    """A folder the run will create or write into: not an existing file, and its
    nearest existing parent a folder this process can write in (a read-only disk is
    found here, not after the work)."""
    import tempfile

    path = Path(path)
    if str(path).strip() in ("", "."):
        fail(command, f"{name}: empty path; give a folder")
    if path.exists() and not path.is_dir():
        fail(command, f"{name} {path}: exists and is not a folder")
    probe = path
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        fail(command, f"{name} {path}: cannot create it: {probe} is not a folder")
    try:
        tempfile.TemporaryDirectory(dir=probe, prefix=".draco-write-test-").cleanup()
    except OSError as e:
        fail(command, f"{name} {path}: cannot write in {probe} ({e.strerror or e})")


def check_checkpoint(command: str, name: str, path, keys: tuple[str, ...], what: str) -> dict:
    """A PyTorch checkpoint option: loadable, a dict holding ``keys``; returns it. (torch is
    imported by train.checkpoints, only when an option names a checkpoint.)"""
    check_input_file(command, name, path)
    from ..train.checkpoints import CheckpointError, read_checkpoint

    try:
        return read_checkpoint(path, keys, what, name)
    except CheckpointError as e:
        fail(command, str(e))


def same_file(a, b) -> bool:
    """True when paths a and b name the same file (resolved, or hard/soft links to one)."""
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
    p = Path(model)
    return [p, p.with_suffix(".json")] if p.suffix.lower() == ".onnx" else []


def intrinsics_input(intrinsics):
    """The intrinsics file when -K names one (not a preset)."""
    if intrinsics is None:
        return []
    p = Path(intrinsics)
    return [p] if p.is_file() else []
