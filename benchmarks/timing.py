"""Timing helpers shared by the benchmarks."""
from __future__ import annotations

import io
import statistics
import subprocess
import tarfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def median_s(fn, n: int) -> float:
    """Median wall time in seconds of n calls of fn, after one warm-up call."""
    fn()
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def extract_package(ref: str, into: Path) -> Path:
    """draco_cli/ as it is at git ref, extracted under into/ (into/draco_cli); into."""
    blob = subprocess.run(["git", "-C", str(ROOT), "archive", ref, "draco_cli"],
                          check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(blob)) as tar:
        tar.extractall(into, filter="data")
    return into
