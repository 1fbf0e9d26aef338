"""Umeyama and RANSAC: known answers, properties, robustness, degeneracy."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from draco_cli.metrics import rotation_error_deg
from draco_cli.geometry.pose import (DegenerateError, box_corners, estimate_pose, ransac_similarity,
                            umeyama)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def similarity_case(seed: int, n: int = 200):
    rng = np.random.default_rng(seed)
    R = random_rotation(rng)
    s = rng.uniform(0.05, 20.0)
    t = rng.uniform(-5, 5, 3)
    src = rng.uniform(-0.5, 0.5, (n, 3))
    return src, s * src @ R.T + t, s, R, t, rng


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_umeyama_recovers_clean_similarity(seed):
    src, dst, s, R, t, _ = similarity_case(seed)
    s2, R2, t2 = umeyama(src, dst)
    assert abs(s2 - s) < 1e-6 * s
    assert np.abs(R2 - R).max() < 1e-6
    assert np.abs(t2 - t).max() < 1e-6 * max(1.0, s)
    assert np.isclose(np.linalg.det(R2), 1.0)


def test_umeyama_never_returns_a_reflection():
    src, dst, *_ = similarity_case(1)
    mirrored = dst * [-1, 1, 1]
    _, R, _ = umeyama(src, mirrored)
    assert np.isclose(np.linalg.det(R), 1.0)


def test_umeyama_weights_ignore_zero_weighted_points():
    src, dst, s, R, t, rng = similarity_case(2)
    dst[:50] += rng.normal(0, 10, (50, 3))
    w = np.ones(len(src))
    w[:50] = 0
    s2, R2, t2 = umeyama(src, dst, w)
    assert abs(s2 - s) < 1e-6 * s and np.abs(R2 - R).max() < 1e-6


@pytest.mark.parametrize("src", [
    np.zeros((2, 3)),                                    # too few
    np.zeros((10, 3)),                                   # no spread
    np.outer(np.linspace(0, 1, 10), [1.0, 2.0, 3.0]),    # collinear
])
def test_umeyama_degenerate_inputs_raise(src):
    with pytest.raises(DegenerateError):
        umeyama(src, src + 1.0)


def test_umeyama_rejects_nan():
    src, dst, *_ = similarity_case(3)
    dst[4, 1] = np.nan
    with pytest.raises(DegenerateError, match="NaN"):
        umeyama(src, dst)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.0, 0.5))
def test_ransac_survives_gross_outliers(seed, outlier_fraction):
    src, dst, s, R, t, rng = similarity_case(seed, n=400)
    k = int(outlier_fraction * len(src))
    bad = rng.choice(len(src), k, replace=False)
    dst[bad] = rng.uniform(dst.min(0) - s, dst.max(0) + s, (k, 3))
    res = ransac_similarity(src, dst, seed=seed)
    assert rotation_error_deg(res.R, R) < 1.0
    assert abs(res.s - s) < 0.01 * s
    assert np.linalg.norm(res.t - t) < 0.01 * s
    assert res.inlier_ratio >= 1 - outlier_fraction - 0.02


def test_plain_umeyama_fails_where_ransac_does_not():
    src, dst, s, R, t, rng = similarity_case(7, n=400)
    bad = rng.choice(len(src), 200, replace=False)
    dst[bad] = rng.uniform(dst.min(0) - s, dst.max(0) + s, (200, 3))
    _, R_plain, _ = umeyama(src, dst)
    res = ransac_similarity(src, dst)
    assert rotation_error_deg(R_plain, R) > 5.0
    assert rotation_error_deg(res.R, R) < 1.0


def test_ransac_is_deterministic_for_a_seed():
    src, dst, s, R, t, rng = similarity_case(8, n=300)
    dst[:100] = rng.normal(size=(100, 3))
    a = ransac_similarity(src, dst, seed=5)
    b = ransac_similarity(src, dst, seed=5)
    assert np.array_equal(a.R, b.R) and a.iterations == b.iterations


def test_ransac_stops_early_on_clean_data():
    src, dst, *_ = similarity_case(9, n=1000)
    assert ransac_similarity(src, dst, max_iterations=2000).iterations <= 64


def test_ransac_degenerate_raises():
    line = np.outer(np.linspace(0, 1, 50), [1.0, 0.0, 0.0])
    with pytest.raises(DegenerateError):
        ransac_similarity(line, line * 2)
    with pytest.raises(DegenerateError):
        ransac_similarity(np.zeros((2, 3)), np.zeros((2, 3)))


def test_estimate_pose_size_and_box():
    rng = np.random.default_rng(0)
    extent = np.array([0.4, 0.2, 0.8])                   # NOCS-space box of the object
    p = 0.5 + rng.uniform(-0.5, 0.5, (2000, 3)) * extent
    p[:4] = 0.5 + np.array([[1, 1, 1], [-1, -1, -1], [1, -1, 1], [-1, 1, -1]]) * extent / 2
    R = random_rotation(rng)
    s, t = 2.5, np.array([0.1, -0.2, 3.0])
    cam = s * (p - 0.5) @ R.T + t
    pose = estimate_pose(p, cam)
    assert np.allclose(pose.size, s * extent, rtol=1e-6)
    assert np.allclose(pose.T_cam_obj[:3, :3], s * R, atol=1e-6)
    corners = box_corners(pose.R, pose.t, pose.size)
    assert np.allclose(np.sort(np.linalg.norm(corners - t, axis=1)),
                       np.full(8, np.linalg.norm(s * extent) / 2))
    d = pose.to_json()
    assert set(d) >= {"rotation", "translation", "scale", "size", "T_cam_obj", "box_corners",
                      "inlier_ratio"}
