"""LO-RANSAC (issue 13): known answers, outliers, noise, seed stability, degenerate input."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from draco_cli.metrics import rotation_error_deg
from draco_cli.geometry.pose import (ADAPTIVE, AMBIGUOUS_DEG, AMBIGUOUS_RATIO, DegenerateError, Pose,
                            PoseAlternative, estimate_pose, ransac_similarity, rescale, umeyama)
from test_pose import random_rotation, similarity_case


def noisy_case(seed: int, n: int = 3000, outliers: float = 0.3, noise: float = 0.02):
    src, dst, s, R, t, rng = similarity_case(seed, n)
    dst = dst + rng.normal(0, noise * s, dst.shape)
    k = int(outliers * n)
    bad = rng.choice(n, k, replace=False)
    dst[bad] = rng.uniform(dst.min(0), dst.max(0), (k, 3))
    true = np.ones(n, bool)
    true[bad] = False
    return src, dst, s, R, t, true


@pytest.mark.parametrize("lo", [True, False])
def test_zero_inlier_case_is_degenerate(lo):
    """The issue-13 crash: no 3 points agree with any hypothesis."""
    rng = np.random.default_rng(1)
    with pytest.raises(DegenerateError, match="inlier distance"):
        estimate_pose(rng.uniform(0, 1, (3, 3)), rng.uniform(-.5, .5, (3, 3)) + [0, 0, 2],
                      seed=1, lo=lo)


def test_most_random_triples_raise_degenerate_and_nothing_else():
    for seed in range(40):
        rng = np.random.default_rng(seed)
        try:
            p = estimate_pose(rng.uniform(0, 1, (3, 3)), rng.uniform(-.5, .5, (3, 3)) + 2,
                              seed=seed)
        except DegenerateError:
            continue
        assert np.isfinite(p.T_cam_obj).all()


def test_exact_correspondences_give_the_exact_pose():
    src, dst, s, R, t, _ = similarity_case(11, n=500)
    res = ransac_similarity(src, dst, seed=3)
    assert abs(res.s - s) < 1e-9 * s
    assert np.abs(res.R - R).max() < 1e-9
    assert np.abs(res.t - t).max() < 1e-9 * max(1.0, s)
    assert res.inliers.all()
    assert res.alternatives == [] or all(a[0] < res.score for a in res.alternatives)


@pytest.mark.parametrize("outliers", [0.3, 0.7])
def test_outliers_rejected_exactly(outliers):
    src, dst, s, R, t, true = noisy_case(12, n=2000, outliers=outliers, noise=0.0)
    res = ransac_similarity(src, dst, seed=0)
    assert np.abs(res.R - R).max() < 1e-9
    assert abs(res.s - s) < 1e-8 * s
    assert np.array_equal(res.inliers, true)


@pytest.mark.parametrize("outliers", [0.0, 0.3, 0.7])
def test_noisy_maps_near_the_inlier_oracle(outliers):
    """Gaussian noise 0.02 of the size, inlier distance 0.03: within 1.5x of Umeyama on the
    true inliers (median of a few scenes), and nearly every true inlier kept."""
    ratios, kept = [], []
    for seed in range(5):
        src, dst, s, R, t, true = noisy_case(100 + seed, outliers=outliers)
        res = ransac_similarity(src, dst, seed=seed, adapt=ADAPTIVE)
        _, Ro, _ = umeyama(src[true], dst[true])
        ratios.append(rotation_error_deg(res.R, R) / max(rotation_error_deg(Ro, R), 0.02))
        kept.append((res.inliers & true).sum() / true.sum())
        assert (res.inliers & ~true).sum() < 0.02 * true.sum()
    assert np.median(ratios) < 1.5
    assert min(kept) > 0.95


def test_lo_beats_the_old_method_on_noisy_maps():
    src, dst, s, R, t, _ = noisy_case(7)
    new = rotation_error_deg(ransac_similarity(src, dst, seed=0, adapt=ADAPTIVE).R, R)
    old = rotation_error_deg(ransac_similarity(src, dst, seed=0, lo=False).R, R)
    assert new < 0.5 * old


def test_seed_barely_matters_with_structured_outliers():
    """25 % of the points follow the object turned 180 deg (a front/back confusion)."""
    src, dst, s, R, t, rng = similarity_case(21, n=3000)
    flip = np.diag([-1.0, 1.0, -1.0])
    a = rng.choice(3000, 750, replace=False)
    dst[a] = s * src[a] @ (R @ flip).T + t
    dst += rng.normal(0, 0.02 * s, dst.shape)
    Rs = [ransac_similarity(src, dst, seed=sd).R for sd in range(6)]
    assert max(rotation_error_deg(Ri, Rs[0]) for Ri in Rs) < 0.5
    assert rotation_error_deg(Rs[0], R) < 1.0


def test_deterministic_for_a_seed():
    src, dst, *_ = noisy_case(8)
    a, b = ransac_similarity(src, dst, seed=5), ransac_similarity(src, dst, seed=5)
    assert np.array_equal(a.R, b.R) and np.array_equal(a.inliers, b.inliers)
    assert a.iterations == b.iterations and a.threshold == b.threshold


def test_fixed_inlier_distance_when_not_adapted():
    src, dst, s, R, t, true = noisy_case(9, noise=0.005)
    res = ransac_similarity(src, dst, seed=0, adapt=(1.0, 1.0))
    assert res.threshold == 0.03
    d = np.linalg.norm(res.s * src @ res.R.T + res.t - dst, axis=1)
    assert np.array_equal(res.inliers, d < 0.03 * res.s)


def test_bad_arguments_are_value_errors():
    src, dst, *_ = similarity_case(1, n=50)
    with pytest.raises(ValueError):
        ransac_similarity(src, dst, adapt=(2.0, 1.0))
    with pytest.raises(ValueError):
        ransac_similarity(src, dst, threshold=0.0)


coords = st.floats(-1e3, 1e3, allow_nan=False, width=64)


@st.composite
def small_inputs(draw):
    n = draw(st.integers(0, 12))
    kind = draw(st.sampled_from(["random", "duplicate", "collinear", "planar", "zero",
                                 "exact", "tiny"]))
    p = draw(hnp.arrays(np.float64, (n, 3), elements=st.floats(0, 1, width=64)))
    c = draw(hnp.arrays(np.float64, (n, 3), elements=coords))
    if kind == "duplicate" and n:
        p[:] = p[0]
    elif kind == "collinear" and n:
        p = 0.5 + np.outer(np.linspace(-0.5, 0.5, n), [0.3, 0.2, 0.1])
    elif kind == "planar":
        p[:, 2] = 0.5
    elif kind == "zero":
        c[:] = 0.0
    elif kind == "exact" and n:
        R = random_rotation(np.random.default_rng(n))
        c = 2.0 * (p - 0.5) @ R.T + [0, 0, 3]
    elif kind == "tiny":
        c = c * 1e-9
    return p, c, draw(st.integers(0, 2**16)), draw(st.booleans())


@settings(max_examples=300, deadline=None)
@given(small_inputs())
def test_small_or_degenerate_inputs_give_a_finite_pose_or_degenerate_error(case):
    p, c, seed, lo = case
    try:
        pose = estimate_pose(p, c, seed=seed, lo=lo)
    except DegenerateError:
        return
    assert np.isfinite(pose.R).all() and np.isfinite(pose.t).all()
    assert np.isfinite(pose.s) and pose.s > 0 and np.isfinite(pose.size).all()
    assert np.isclose(np.linalg.det(pose.R), 1.0)
    assert pose.inlier_ratio * pose.n_points >= 3 - 1e-9


def _no_agreement_maps(h=80, w=96, n=40, seed=0):
    """Maps whose object pixels all carry one NOCS value: no pose (DegenerateError)."""
    rng = np.random.default_rng(seed)
    mask = np.zeros((h, w), bool)
    mask.flat[rng.choice(h * w, n, replace=False)] = True
    nocs = np.full((h, w, 3), 0.25)
    depth = np.where(mask, rng.uniform(1.0, 5.0, (h, w)), 0.0)
    return nocs, mask, depth


def test_evaluate_counts_a_degenerate_view_as_a_failed_pose():
    from draco_cli import evaluate as E

    nocs, mask, depth = _no_agreement_maps()
    K = np.array([[100.0, 0, 48], [0, 100.0, 40], [0, 0, 1]])
    row = E.Row()
    E.pose_scores(row, nocs, mask, depth, K, np.eye(4), [0.4, 0.3, 0.9], seed=0)
    assert row.rot_err == [np.inf] and row.poses[0]["pred"] == []


def test_draco_pose_degenerate_maps_one_line(rendered, capsys, tmp_path):
    import cv2

    from draco_cli.cli.app import main

    folder = rendered["car"] / "car_00000"
    h, w = cv2.imread(str(folder / "001.rgb.png")).shape[:2]
    nocs, mask, depth = _no_agreement_maps(h, w)
    cv2.imwrite(str(tmp_path / "n.png"), (nocs[..., ::-1] * 65535).astype(np.uint16))
    cv2.imwrite(str(tmp_path / "m.png"), mask.astype(np.uint8) * 255)
    np.save(tmp_path / "d.npy", depth.astype(np.float32))
    code = main([str(a) for a in ["pose", folder / "001.rgb.png", "-K", folder / "cameras.json",
                                  "--nocs", tmp_path / "n.png", "--mask", tmp_path / "m.png",
                                  "--depth", tmp_path / "d.npy", "--out", tmp_path / "p.json"]])
    err = capsys.readouterr().err
    assert code == 2 and "degenerate" in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "p.json").exists()


# ---------------------------------------------------------------- ambiguity (issue 13)
FLIP = np.diag([-1.0, 1.0, -1.0])      # the object turned 180 deg about its up axis


def two_pose_case(seed: int, share: float, n: int = 3000, noise: float = 0.005):
    """NOCS points in [0, 1] and camera points of which ``share`` follow the object
    turned 180 deg (R @ FLIP), the rest R: two poses the maps support."""
    src, dst, s, R, t, rng = similarity_case(seed, n)
    b = rng.choice(n, int(share * n), replace=False)
    dst[b] = s * src[b] @ (R @ FLIP).T + t
    dst += rng.normal(0, noise * s, dst.shape)
    return src + 0.5, dst, R, R @ FLIP


@pytest.mark.parametrize("seed", range(4))
def test_two_equally_supported_poses_are_ambiguous_with_both_candidates(seed):
    nocs, cam, Ra, Rb = two_pose_case(30 + seed, share=0.5)
    pose = estimate_pose(nocs, cam, seed=seed)
    assert pose.ambiguous
    rival = max(pose.alternatives, key=lambda a: a.score)
    assert rival.score >= AMBIGUOUS_RATIO * pose.score and rival.angle_to_best_deg > 179
    assert rival.angle_to_best_deg == pytest.approx(rotation_error_deg(pose.R, rival.R))
    got = sorted([rotation_error_deg(pose.R, Ra), rotation_error_deg(rival.R, Ra)])
    assert got[0] < 0.5 and got[1] > 179.5       # one is Ra, the other Rb
    assert rotation_error_deg(rival.R, Rb) < 0.5 or rotation_error_deg(pose.R, Rb) < 0.5
    assert rival.s == pytest.approx(pose.s, rel=0.01) and rival.size.shape == (3,)


def test_ambiguity_found_on_noisy_maps():
    """Noise 0.02 of the size (predicted maps' level): the rival's score on the 1,024-point
    subset is off by up to ~20 %; with LO_NEAR at 0.9 only 13 of these 20 were found."""
    found = sum(estimate_pose(*two_pose_case(40 + s, share=0.5, noise=0.02)[:2],
                              seed=s).ambiguous for s in range(20))
    assert found >= 19


def test_a_clean_single_pose_is_not_ambiguous():
    src, dst, s, R, t, _ = noisy_case(31, noise=0.005)
    pose = estimate_pose(src + 0.5, dst, seed=0)
    assert not pose.ambiguous and rotation_error_deg(pose.R, R) < 0.5
    assert 0.3 < pose.score <= 1.0               # 70 % inliers, most of them well inside


def test_a_weaker_rival_is_not_ambiguous():
    """70 / 30: the turned pose is a real local optimum, but far below 0.9 of the best."""
    nocs, cam, Ra, _ = two_pose_case(32, share=0.3)
    pose = estimate_pose(nocs, cam, seed=0)
    assert not pose.ambiguous and rotation_error_deg(pose.R, Ra) < 0.5
    assert all(a.score < 0.6 * pose.score for a in pose.alternatives)


@pytest.mark.parametrize("angle, ratio, want", [
    (40.0, 0.95, True), (179.0, 1.0, True), (31.0, AMBIGUOUS_RATIO, True),
    (AMBIGUOUS_DEG, 1.0, False), (20.0, 0.99, False), (40.0, 0.85, False)])
def test_ambiguity_rule(angle, ratio, want):
    """Ambiguous: an alternative more than AMBIGUOUS_DEG away scoring >= AMBIGUOUS_RATIO x."""
    alt = PoseAlternative(np.eye(3), np.zeros(3), 1.0, np.ones(3), 0.5 * ratio, angle)
    near = PoseAlternative(np.eye(3), np.zeros(3), 1.0, np.ones(3), 0.5, 5.0)
    pose = Pose(np.eye(3), np.zeros(3), 1.0, np.ones(3), 0.9, 100, 0.5, [near, alt])
    assert AMBIGUOUS_DEG == 30.0 and AMBIGUOUS_RATIO == 0.9
    assert pose.ambiguous is want and pose.to_json()["ambiguous"] is want


def test_pose_json_carries_score_and_alternatives():
    import json

    nocs, cam, *_ = two_pose_case(33, share=0.5)
    pose = estimate_pose(nocs, cam, seed=1)
    doc = json.loads(json.dumps(pose.to_json(), allow_nan=False))
    assert doc["ambiguous"] is True and doc["score"] == pose.score
    assert set(doc["alternatives"][0]) == {"rotation", "translation", "scale", "size", "score",
                                           "angle_to_best_deg"}
    old = estimate_pose(nocs, cam, seed=1, lo=False)   # no MSAC score: null, not NaN
    doc = json.loads(json.dumps(old.to_json(), allow_nan=False))
    assert doc["score"] is None and doc["alternatives"] == [] and doc["ambiguous"] is False


def test_rescale_gives_the_alternatives_the_known_size():
    nocs, cam, *_ = two_pose_case(34, share=0.5)
    pose = estimate_pose(nocs, cam, seed=0)
    big = rescale(pose, 3.0)
    assert big.ambiguous and big.alternatives[0].s == 3.0
    a, b = pose.alternatives[0], big.alternatives[0]
    assert np.allclose(b.t, a.t * 3.0 / a.s) and np.allclose(b.size, a.size * 3.0 / a.s)
    assert np.array_equal(b.R, a.R) and b.score == a.score
