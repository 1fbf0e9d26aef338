"""Metrics: known answers (the numbers a person can check by hand) and properties."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from draco_cli.metrics import (average_precision, chamfer_distance, greedy_match, iou_3d,
                               pose_map, rotation_error_deg, scale_error, translation_error)


def rot_z(deg):
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


def rot_x(deg):
    a = np.radians(deg)
    return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])


I = np.eye(3)
Z = np.zeros(3)


def test_rotation_error_known_answers():
    assert rotation_error_deg(I, I) == pytest.approx(0, abs=1e-6)
    assert rotation_error_deg(rot_z(30), I) == pytest.approx(30)
    assert rotation_error_deg(rot_x(179), rot_x(-179)) == pytest.approx(2)
    # Symmetric about y: a spin about y is free, a tilt of y is not.
    spin_y = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0.0]])
    assert rotation_error_deg(spin_y, I, symmetric_axis=1) == pytest.approx(0, abs=1e-6)
    assert rotation_error_deg(rot_x(20), I, symmetric_axis=1) == pytest.approx(20)


def test_translation_and_scale_errors():
    assert translation_error([0, 0, 1], [0, 3, 5]) == pytest.approx(5)
    assert scale_error(1.1, 1.0) == pytest.approx(0.1)


@pytest.mark.parametrize("R1, t1, s1, R2, t2, s2, expected", [
    (I, Z, [1, 1, 1], I, Z, [1, 1, 1], 1.0),                        # identical
    (I, Z, [1, 1, 1], I, [0.25, 0, 0], [0.5, 1, 1], 0.5),           # its half along x
    (I, Z, [1, 1, 1], I, [0.5, 0, 0], [1, 1, 1], 1 / 3),            # shifted by half
    (I, Z, [1, 1, 1], I, [2, 0, 0], [1, 1, 1], 0.0),                # apart
    (I, Z, [1, 1, 1], rot_z(45), Z, [1, 1, 1], (2 * (np.sqrt(2) - 1)) / (2 - 2 * (np.sqrt(2) - 1))),
    (I, Z, [2, 1, 1], rot_z(90), Z, [2, 1, 1], 1 / 3),              # a cross: 1 of 2 + 2 - 1
    (I, Z, [1, 1, 1], I, [0.05, 0.05, 0.05], [1, 1, 1], 0.95**3 / (2 - 0.95**3)),
])
def test_iou_known_answers(R1, t1, s1, R2, t2, s2, expected):
    assert iou_3d(R1, np.array(t1, float), s1, R2, np.array(t2, float), s2) == \
        pytest.approx(expected, abs=1e-9)


@settings(max_examples=40, deadline=None)
@given(st.floats(-180, 180), st.floats(-180, 180), st.floats(-1, 1), st.floats(-1, 1))
def test_iou_is_symmetric_and_bounded(a, b, dx, dy):
    R1, R2 = rot_z(a) @ rot_x(b), rot_x(a)
    t2 = np.array([dx, dy, 0.1])
    s1, s2 = [1.0, 0.6, 0.8], [0.7, 1.2, 0.5]
    u = iou_3d(R1, Z, s1, R2, t2, s2)
    v = iou_3d(R2, t2, s2, R1, Z, s1)
    assert 0.0 <= u <= 1.0 and u == pytest.approx(v, abs=1e-9)


def test_iou_matches_monte_carlo():
    rng = np.random.default_rng(0)
    R1, R2 = rot_z(30) @ rot_x(20), rot_x(-40)
    t1, t2 = np.zeros(3), np.array([0.2, -0.1, 0.15])
    s1, s2 = np.array([1.0, 0.5, 0.8]), np.array([0.6, 0.9, 0.7])
    x = rng.uniform(-1.2, 1.2, (400_000, 3))
    in1 = np.all(np.abs((x - t1) @ R1) <= s1 / 2, axis=1)
    in2 = np.all(np.abs((x - t2) @ R2) <= s2 / 2, axis=1)
    mc = (in1 & in2).sum() / (in1 | in2).sum()
    assert iou_3d(R1, t1, s1, R2, t2, s2) == pytest.approx(mc, abs=0.01)


def test_average_precision_known_answers():
    assert average_precision([0.9, 0.8], [True, True], 2) == pytest.approx(1.0)
    assert average_precision([0.9, 0.8], [False, True], 2) == pytest.approx(0.25)
    # TP, FP, TP with 3 GT: recall 1/3 at precision 1, 2/3 at precision 2/3.
    assert average_precision([3, 2, 1], [True, False, True], 3) == pytest.approx(
        1 / 3 + (1 / 3) * (2 / 3))


def test_greedy_match_takes_high_scores_first():
    ok = np.array([[True], [True]])
    tp = greedy_match(np.array([0.2, 0.9]), ok, np.zeros((2, 1)))
    assert tp.tolist() == [False, True]


def test_pose_map_perfect_and_off():
    gt = {"R": I, "t": np.array([0, 0, 1.0]), "size": np.ones(3)}
    exact = {**gt, "score": 1.0}
    off = {"R": rot_z(12), "t": np.array([0.07, 0, 1.0]), "size": np.ones(3), "score": 0.5}
    m = pose_map([{"pred": [exact], "gt": [gt]}, {"pred": [off], "gt": [gt]}])
    assert m["iou"][0.25] == pytest.approx(1.0)
    assert m["pose"][(5.0, 5.0)] == pytest.approx(0.5)       # only the exact one
    assert m["pose"][(15.0, 10.0)] == pytest.approx(1.0)
    assert m["deg"][10.0] == pytest.approx(0.5) and m["cm"][10.0] == pytest.approx(1.0)


def test_chamfer_known_answers():
    a = np.array([[0.0, 0, 0], [1, 0, 0]])
    assert chamfer_distance(a, a) == 0.0
    b = a + [0, 0.1, 0]
    assert chamfer_distance(a, b) == pytest.approx(2 * 0.01)
    c = np.array([[0.0, 0, 0]])
    assert chamfer_distance(a, c) == pytest.approx(0.0 + (0 + 1) / 2)
