"""Bootstrap intervals over instances (pure numpy).

The views of one instance are not independent draws (same shape, same
texture, neighbouring cameras), so the unit a test figure is uncertain over is
the instance: a resample draws instances with replacement and takes all of
their views, and the figure is recomputed on it. The interval is the
percentile interval of the recomputed figures.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

RESAMPLES = 1000
LEVEL = 0.95


def resample_groups(n_groups: int, resamples: int = RESAMPLES, seed: int = 0) -> np.ndarray:
    """Group indices (resamples, n_groups) drawn with replacement from range(n_groups).

    Drawn once and shared by every figure and every row of a report, so that all
    intervals of one report come from the same resampled instance sets.
    """
    return np.random.default_rng(seed).integers(0, n_groups, (resamples, n_groups))


def bootstrap_interval(statistic: Callable[[np.ndarray], float], groups: np.ndarray,
                       draws: np.ndarray, level: float = LEVEL) -> tuple[float, float] | None:
    """Percentile bootstrap interval of a figure computed from N items in groups.

    statistic: item indices (M,) int, repeats allowed, -> the figure (float);
    groups (N,) int in [0, G): the group (instance) of each item;
    draws (B, G) int: B resamples of G groups (resample_groups); a group drawn
    k times contributes its items k times, a group with no items nothing.
    Returns (lo, hi), the (1 - level) / 2 and (1 + level) / 2 percentiles of the
    B recomputed figures (NaN ones, e.g. a mean over a resample without items,
    left out), or None when every one is NaN. The percentiles are order
    statistics (recomputed figures themselves), so that an infinite figure (a
    median error over mostly failed poses) stays infinite instead of NaN.
    """
    groups = np.asarray(groups, int)
    order = np.argsort(groups, kind="stable")              # items, grouped
    counts = np.bincount(groups, minlength=draws.shape[1])
    starts = np.cumsum(counts) - counts
    values = []
    for d in draws:
        lens = counts[d]
        # Position of each drawn item inside `order`: its group's start plus its rank.
        first = np.repeat(starts[d] - (np.cumsum(lens) - lens), lens)
        idx = order[first + np.arange(lens.sum())]
        values.append(statistic(idx) if len(idx) else np.nan)
    values = np.asarray(values, float)
    values = values[~np.isnan(values)]
    if not len(values):
        return None
    lo, hi = np.percentile(values, [50 * (1 - level), 50 * (1 + level)], method="inverted_cdf")
    return float(lo), float(hi)
