"""A per-machine cache of graphs already optimised by ONNX Runtime.

Creating the first session of a process spends most of its time in ONNX Runtime's
graph optimisation (the NCHWc layout, fusions): 84-124 ms for the car model on the
development machine, against 47 ms for loading the same graph saved after
optimisation, with optimisation off, and byte-equal outputs (docs/RESULTS.md,
"Inference on ONNX Runtime's CPU provider"). The optimised graph holds ONNX
Runtime's internal operators laid out for this CPU's vector width, so it is only
valid for the same ONNX Runtime version on the same kind of CPU: both are in the
cache key, with the model's sha256 and the optimisation level.

The same folder remembers which model files were hashed already (file_sha256): the
card's sha256 check costs 16 ms a start for a 15 MB model, and a file whose size,
modification and change times and inode are those recorded when it was hashed is the
file that was hashed (git's index decides the same way; the change time cannot be set
back by a user).

The folder is ``$DRACO_CACHE_DIR``, else ``$XDG_CACHE_HOME/draco``, else
``~/.cache/draco``; ``DRACO_CACHE_DIR=off`` turns the cache off. The cache never
makes a command fail: an unwritable folder or a damaged entry only costs the
optimisation time.
"""
from __future__ import annotations

import hashlib
import json
import os
import platform
from pathlib import Path

CACHE_ENV = "DRACO_CACHE_DIR"
OFF = "off"


def cache_dir() -> Path | None:
    """The cache folder (not created here), or None when the cache is off."""
    given = os.environ.get(CACHE_ENV)
    if given is not None:
        return None if given.strip().lower() in (OFF, "") else Path(given)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "draco"


def cpu_signature() -> str:
    """What decides ONNX Runtime's kernels and layouts on this machine: the architecture
    and, on Linux, the CPU's feature flags (AVX2 / AVX-512 / VNNI...)."""
    flags = ""
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            for line in f:
                if line.startswith(("flags", "Features")):   # x86 / ARM
                    flags = " ".join(sorted(line.split(":", 1)[1].split()))
                    break
    except OSError:
        flags = platform.processor()
    return f"{platform.machine()}|{flags}"


def entry_name(model_sha256: str, level: str, ort_version: str, cpu: str) -> str:
    """The cache file's name for one model, optimisation level, ONNX Runtime and CPU."""
    key = hashlib.sha256("\n".join([model_sha256, level, ort_version, cpu]).encode())
    return f"{model_sha256[:16]}-{level}-{key.hexdigest()[:16]}.onnx"


def entry_path(model_sha256: str, level: str, ort_version: str) -> Path | None:
    """Where this machine's optimised copy of the model is or would be; None when off."""
    folder = cache_dir()
    if folder is None:
        return None
    return folder / entry_name(model_sha256, level, ort_version, cpu_signature())


def staging_path(entry: Path) -> Path | None:
    """A fresh temporary name beside ``entry`` for ONNX Runtime to write the optimised
    graph to (renamed into place once the session exists, so a reader never sees half a
    file); None when the folder cannot be made."""
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return entry.with_name(f".{entry.name}.{os.getpid()}.{os.urandom(4).hex()}.tmp")


def write(entry: Path, data: bytes) -> None:
    """``data`` into the cache at ``entry`` (through a temporary name); failures ignored."""
    tmp = staging_path(entry)
    if tmp is None:
        return
    try:
        tmp.write_bytes(data)
    except OSError:
        pass
    publish(tmp, entry)


def publish(tmp: Path, entry: Path) -> None:
    """Move a written graph into place; on any failure leave no temporary file behind."""
    try:
        if tmp.is_file() and tmp.stat().st_size > 0:
            os.replace(tmp, entry)
    except OSError:
        pass
    finally:
        discard(tmp)


def discard(path: Path) -> None:
    """Remove an entry ONNX Runtime could not load (damaged, or from another build), or a
    temporary file; never fails."""
    try:
        path.unlink(missing_ok=True)
    except OSError:
        pass


def _stat_key(st: os.stat_result) -> list[int]:
    return [st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_ino, st.st_dev]


def file_sha256(path: Path, digest) -> str:
    """The file's sha256: remembered from an earlier start when its stat is unchanged,
    else ``digest(path)`` (and remembered). Never fails for the cache's sake."""
    folder = cache_dir()
    try:
        st = path.stat()
        real = str(path.resolve())
    except OSError:
        return digest(path)
    stamp = folder / "hashed" / (hashlib.sha256(real.encode()).hexdigest()[:24] + ".json") \
        if folder is not None else None
    if stamp is not None:
        try:
            known = json.loads(stamp.read_text())
            if known.get("path") == real and known.get("stat") == _stat_key(st):
                return str(known["sha256"])
        except (OSError, ValueError, KeyError, AttributeError):
            pass
    sha = digest(path)
    if stamp is not None:
        write(stamp, json.dumps({"path": real, "stat": _stat_key(st), "sha256": sha}).encode())
    return sha
