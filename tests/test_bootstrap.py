"""Bootstrap intervals over instances: known answers and properties."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from draco_cli.bootstrap import bootstrap_interval, resample_groups


def _mean_of(values):
    values = np.asarray(values, float)
    return lambda idx: float(values[idx].mean())


def test_two_instances_give_the_whole_range():
    # Resampling 2 instances (values 0 and 1) gives means 0, 0.5, 1 with probability
    # 1/4, 1/2, 1/4: the 2.5 and 97.5 percentiles are 0 and 1.
    draws = resample_groups(2, 1000, seed=0)
    assert bootstrap_interval(_mean_of([0.0, 1.0]), np.array([0, 1]), draws) == (0.0, 1.0)


def test_mean_of_coin_flips_matches_the_normal_interval():
    # 400 instances, half 1 and half 0: the mean's interval is 0.5 +- 1.96 sqrt(0.25 / 400).
    values = np.repeat([0.0, 1.0], 200)
    lo, hi = bootstrap_interval(_mean_of(values), np.arange(400), resample_groups(400, 2000, 3))
    half = 1.96 * np.sqrt(0.25 / 400)
    assert abs(lo - (0.5 - half)) < 0.2 * half and abs(hi - (0.5 + half)) < 0.2 * half


def test_views_of_one_instance_move_together():
    # 10 instances of 5 identical views each: resampling instances is resampling 10
    # values, far wider than treating the 50 views as independent.
    rng = np.random.default_rng(0)
    values = np.repeat(rng.normal(size=10), 5)
    stat = _mean_of(values)
    by_instance = bootstrap_interval(stat, np.repeat(np.arange(10), 5), resample_groups(10))
    by_view = bootstrap_interval(stat, np.arange(50), resample_groups(50))
    assert by_instance[1] - by_instance[0] > 1.8 * (by_view[1] - by_view[0])
    # and it equals the bootstrap of the 10 instance values themselves (same draws).
    assert np.allclose(by_instance, bootstrap_interval(_mean_of(values[::5]), np.arange(10),
                                                       resample_groups(10)))


def test_groups_need_not_be_sorted_and_may_be_empty():
    # Instance 1 has no items (a row that measured nothing there): a resample of it alone
    # has no figure and is left out; instances given in any order.
    values = np.array([3.0, 1.0, 3.0, 1.0])
    groups = np.array([2, 0, 2, 0])
    lo, hi = bootstrap_interval(_mean_of(values), groups, resample_groups(3, 500, 1))
    assert (lo, hi) == (1.0, 3.0)
    assert bootstrap_interval(_mean_of([]), np.zeros(0, int), resample_groups(2, 50)) is None


def test_an_infinite_figure_stays_infinite():
    # A median over mostly failed poses is inf; the interval keeps it rather than NaN.
    values = np.array([1.0, np.inf, np.inf])
    lo, hi = bootstrap_interval(lambda idx: float(np.median(values[idx])), np.arange(3),
                                resample_groups(3, 500))
    assert lo == 1.0 and hi == np.inf


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=30),
       st.integers(1, 8), st.integers(0, 2 ** 32 - 1))
def test_interval_properties(values, n_groups, seed):
    values = np.asarray(values)
    groups = np.arange(len(values)) % n_groups
    draws = resample_groups(n_groups, 200, seed)
    stat = _mean_of(values)
    lo, hi = bootstrap_interval(stat, groups, draws)
    tol = 1e-9 * (1 + np.abs(values).max())
    # Ordered, inside the range of the data, reproducible from the seed.
    assert values.min() - tol <= lo <= hi <= values.max() + tol
    assert bootstrap_interval(stat, groups, resample_groups(n_groups, 200, seed)) == (lo, hi)
    # A constant figure, or a single instance, has a zero-width interval.
    const = bootstrap_interval(lambda idx: 7.0, groups, draws)
    assert const == (7.0, 7.0)
    one = bootstrap_interval(stat, np.zeros(len(values), int), resample_groups(1, 20, seed))
    assert np.allclose(one, stat(np.arange(len(values))))
