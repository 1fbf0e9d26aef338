"""One render at a time per output folder: an flock on OUT/.draco-render.lock."""
from __future__ import annotations

import fcntl
import os
from contextlib import contextmanager
from pathlib import Path

from .generate import LOCK_NAME, RenderError


@contextmanager
def render_lock(out: Path):
    """Hold out/.draco-render.lock (fcntl.flock) while rendering into ``out``.

    A second render into the same folder fails at once with RenderError. The
    folder is made here when missing (and removed again if the run leaves it empty).
    """
    if out.exists() and not out.is_dir():
        raise RenderError(f"{out}: exists and is not a folder")
    made = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise RenderError(f"{out}: cannot write here ({e.strerror or e})") from None
    path = out / LOCK_NAME
    try:
        fd = _lock(path, out)
    except BaseException:
        if made:
            _remove_if_empty(out)
        raise
    try:
        yield
    finally:
        try:
            path.unlink()          # removed while held, so that no one locks a stale file
        except OSError:
            pass
        os.close(fd)
        if made:
            _remove_if_empty(out)


def _remove_if_empty(folder: Path) -> None:
    try:
        folder.rmdir()
    except OSError:
        pass


def _lock(path: Path, out: Path) -> int:
    """An open descriptor of path holding its exclusive flock; RenderError when another
    render holds it or the folder cannot be written."""
    fd = None
    try:
        for _ in range(10):
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise RenderError(f"{out}: another draco render is writing into this folder; "
                                  "wait for it to finish or choose another --out") from None
            try:    # the file we locked may have been removed by a run just ending
                if os.stat(path).st_ino == os.fstat(fd).st_ino:
                    return fd
            except FileNotFoundError:
                pass
            os.close(fd)
            fd = None
        raise RenderError(f"{out}: cannot lock {path}")
    except OSError as e:
        if fd is not None:
            os.close(fd)
        raise RenderError(f"{out}: cannot write here ({e.strerror or e})") from None
    except BaseException:
        if fd is not None:
            os.close(fd)
        raise
