"""T_cano and N_depth geometry: known answers, properties, and ground-truth renders."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st

from draco_cli import canon
from draco_cli.dataset import load_dataset, load_instance
from draco_cli.geometry.pose import umeyama


def rot(seed: int) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=4)
    q /= np.linalg.norm(q)
    a, b, c, d = q
    return np.array([[a*a+b*b-c*c-d*d, 2*(b*c-a*d), 2*(b*d+a*c)],
                     [2*(b*c+a*d), a*a-b*b+c*c-d*d, 2*(c*d-a*b)],
                     [2*(b*d-a*c), 2*(c*d+a*b), a*a-b*b-c*c+d*d]])


def test_keypoint_points_known_answer():
    K = np.array([[100.0, 0, 10], [0, 100.0, 5], [0, 0, 1]])
    depth = np.zeros((12, 20))
    depth[5, 10] = 2.0
    depth[7, 12] = 3.0
    kp = np.array([[10, 5, 1], [12.2, 6.8, 1], [3, 3, 1], [12, 7, 0], [30, 2, 1]], float)
    pts, ok = canon.keypoint_points(kp, depth, K)
    assert ok.tolist() == [True, True, False, False, False]   # no depth, hidden, outside
    assert np.allclose(pts[0], [0, 0, 2])
    assert np.allclose(pts[1], [(12.2 - 10) / 100 * 3, (6.8 - 5) / 100 * 3, 3])
    mask = np.zeros((12, 20), bool)
    mask[5, 10] = True                       # the second keypoint's pixel is background
    _, ok = canon.keypoint_points(kp, depth, K, mask)
    assert ok.tolist() == [True, False, False, False, False]


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.2, 5.0))
def test_view_t_cano_maps_the_camera_shape_into_the_cube(seed, s):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(12, 3))
    X -= X.mean(0)
    R, A = rot(seed), rot(seed + 1)
    t = rng.normal(size=3) + [0, 0, 4]
    Y = X @ R.T
    P = s * Y @ A.T + t
    a = canon.view_alignment(Y, P, np.ones(12, bool))
    assert a is not None
    M = canon.view_t_cano(X, R, a)
    nocs = P @ M[:3, :3].T + M[:3, 3]
    c = 0.85 / (X.max(0) - X.min(0)).max()
    assert np.allclose(nocs, c * X + 0.5, atol=1e-8)
    assert np.isclose((nocs.max(0) - nocs.min(0)).max(), 0.85)


def test_view_alignment_fails_cleanly():
    rng = np.random.default_rng(0)
    Y = rng.normal(size=(8, 3))
    assert canon.view_alignment(Y, Y, np.array([1, 1, 1, 0, 0, 0, 0, 0], bool)) is None
    assert canon.view_alignment(Y, rng.normal(size=(8, 3)), np.ones(8, bool)) is None


def test_rotation_mean_ignores_outliers():
    R0 = rot(3)
    rng = np.random.default_rng(1)
    Rs = []
    for i in range(40):
        w = rng.normal(size=3) * np.radians(3)
        th = np.linalg.norm(w)
        k = w / th
        Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        Rs.append((np.eye(3) + np.sin(th) * Kx + (1 - np.cos(th)) * Kx @ Kx) @ R0)
    Rs += [rot(100 + i) for i in range(10)]                     # 20 % wild views
    mean, keep = canon.rotation_mean(np.array(Rs))
    assert keep[:40].all() and not keep[40:].any()
    ang = np.degrees(np.arccos(np.clip((np.trace(mean @ R0.T) - 1) / 2, -1, 1)))
    assert ang < 1.5


def _n_depth_vs_gt(d, Q0):
    Rc = Q0 @ d.T_world_cam[:, :3, :3]           # cam -> canonical, per view
    M, valid, stats = canon.instance_t_cano(Rc, np.ones(len(Rc), bool), d.T_world_cam,
                                            d.depth, d.mask, d.K)
    assert valid.all()
    assert stats["views_in_mean"] == len(Rc)
    src, dst = [], []
    for v in range(len(Rc)):
        nd = canon.n_depth(M[v], d.depth[v], d.mask[v], d.K)
        m = d.mask[v] & (d.nocs[v].max(-1) > 0)
        src.append(nd[m])
        dst.append(d.nocs[v][m])
    src, dst = np.concatenate(src), np.concatenate(dst)
    s, R, t = umeyama(src, dst)
    err = np.linalg.norm(s * src @ R.T + t - dst, axis=1)
    return s, R, err


def test_n_depth_equals_gt_nocs_up_to_one_transform(rendered):
    """With ground-truth depth and a perfect canonicalizer (any fixed frame Q0),
    N_depth of every view of an instance equals the GT NOCS up to one similarity."""
    info = load_dataset(rendered["car"])
    d = load_instance(info, info.instances[0])
    Q0 = rot(7)                                  # an arbitrary canonical frame
    s, R, err = _n_depth_vs_gt(d, Q0)
    assert np.median(err) < 3e-3 and err.mean() < 5e-3
    assert np.allclose(R, Q0.T, atol=1e-3)       # the transform is the frame, nothing else
    # A frame along the object's axes (C3DPO's usually is, up to order and sign):
    # the box of the seen surface is then the NOCS box, and the scale is ~1.
    Q1 = np.array([[0, 0, -1], [0, 1, 0], [1, 0, 0]], float)
    s, R, err = _n_depth_vs_gt(d, Q1)
    assert np.allclose(R, Q1.T, atol=1e-3) and abs(s - 1) < 0.05 and err.mean() < 5e-3
