"""benchmarks/pose_tail.py: each view falls in exactly one kind of result; bad input is one
line."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from hypothesis import given, strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import pose_tail  # noqa: E402
from clitools import benchmark_error  # noqa: E402


def test_known_views():
    rot = np.array([5.0, 170.0, 60.0, 10.0, np.inf])
    trans = np.array([3.0, 4.0, 2.0, 20.0, np.inf])
    assert pose_tail.tail_shares(rot, trans) == {"within": 20.0, "flip": 20.0,
                                                 "rot 30-150": 20.0, "t > 15 cm": 20.0,
                                                 "no pose": 20.0}


errors = st.one_of(st.floats(0, 180), st.just(np.inf))


@given(st.lists(st.tuples(errors, st.floats(0, 100)), min_size=1, max_size=50))
def test_shares_add_up(views):
    rot = np.array([r for r, _ in views])
    trans = np.where(np.isfinite(rot), [t for _, t in views], np.inf)
    assert np.isclose(sum(pose_tail.tail_shares(rot, trans).values()), 100.0)


def test_ray_errors_known_answer():
    t_true = np.array([[0.0, 0.0, 2.0], [3.0, 0.0, 4.0]])
    t_pred = np.array([[0.1, 0.0, 1.8], [3.0, 0.0, 4.0]]) + [[0, 0, 0], [0.6, 0.0, 0.8]]
    along, across = pose_tail.ray_errors(t_pred, t_true)
    assert np.allclose(along, [-0.2, 1.0]) and np.allclose(across, [0.1, 0.0])


def test_one_size_for_every_object_correlates_minus_one():
    sizes = [0.9, 1.0, 1.1, 1.05]
    poses = [{"pred": [{"t": [0, 0, 2 / s], "size": [1.0, 0, 0]}],
              "gt": [{"t": [0, 0, 2], "size": [s, 0, 0]}]} for s in sizes]
    poses.append({"pred": [], "gt": [{"t": [0, 0, 1.0], "size": [1.0, 0, 0]}]})
    d = pose_tail.distance_table(poses)
    assert np.isclose(d["corr(ratio, true size)"], -1.0, atol=0.02)
    assert np.isclose(d["size ratio median"], np.median([1 / s for s in sizes]))
    # past 15 cm: the 0.9 car too far (2.22 m), the 1.1 car too near (1.82 m)
    assert d["misses too near (%)"] == 50.0


def test_not_a_dataset(tmp_path):
    line = benchmark_error(["--data", str(tmp_path / "none"), "car"], "pose_tail")
    assert str(tmp_path / "none") in line
