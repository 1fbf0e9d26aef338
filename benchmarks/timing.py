"""Timing helper shared by the benchmarks."""
from __future__ import annotations

import statistics
import time


def median_s(fn, n: int) -> float:
    """Median wall time in seconds of n calls of fn, after one warm-up call."""
    fn()
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)
