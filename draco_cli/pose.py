"""7-DoF pose and size from NOCS correspondences: Umeyama and RANSAC.

Model (DESIGN.md): X_cam = s * R @ (p - 0.5) + t for a NOCS point p, with
s the object's bounding-box diagonal in camera units. Column vectors
throughout (pytorch3d's alignment uses row vectors; ours do not).

Unlike the NOCS reference code, the RANSAC here samples minimal sets
without replacement, scores hypotheses by inlier count (ties broken by the
inliers' residual), uses an inlier threshold relative to the hypothesis'
own object size, stops early by the standard confidence bound, and refits on
all inliers; see REFERENCE.md for the defects this avoids.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class DegenerateError(ValueError):
    """Points that do not determine a similarity (too few, collinear, no spread)."""


# ---------------------------------------------------------------- Umeyama
def umeyama(src: np.ndarray, dst: np.ndarray, weights: np.ndarray | None = None,
            with_scale: bool = True, allow_reflection: bool = False
            ) -> tuple[float, np.ndarray, np.ndarray]:
    """Least-squares similarity with dst ~ s * R @ src + t.

    src, dst (N, 3); weights (N,) >= 0 or None. Returns s (float), R (3, 3)
    with det +1 (reflections are corrected, unless allow_reflection, which
    aligns frames that may be mirrored) and t (3,).
    Raises DegenerateError for fewer than 3 points (with weight), zero
    spread, or collinear source points.
    """
    src = np.asarray(src, np.float64)
    dst = np.asarray(dst, np.float64)
    if src.ndim != 2 or src.shape[1] != 3 or src.shape != dst.shape:
        raise ValueError(f"umeyama: src and dst must both be (N, 3), got {src.shape} and "
                         f"{dst.shape}")
    if not (np.isfinite(src).all() and np.isfinite(dst).all()):
        raise DegenerateError("umeyama: points hold NaN or infinite values")
    w = np.ones(len(src)) if weights is None else np.asarray(weights, np.float64)
    if w.shape != (len(src),) or (w < 0).any() or not np.isfinite(w).all():
        raise ValueError("umeyama: weights must be (N,) finite and non-negative")
    if (w > 0).sum() < 3:
        raise DegenerateError(f"umeyama: need at least 3 points, got {(w > 0).sum()}")
    w = w / w.sum()
    mu_s, mu_d = w @ src, w @ dst
    a, b = src - mu_s, dst - mu_d
    aw, bw = a * w[:, None], b * w[:, None]
    Saa = aw.T @ a                                   # (3, 3) weighted scatter of src
    var_s = float(np.trace(Saa))
    if var_s <= 1e-24 or float(np.sum(bw * b)) <= 1e-24:
        raise DegenerateError("umeyama: points have no spread (all at one place)")
    # Source spread must be at least 2-D, or the rotation about the line is free.
    ev = np.linalg.eigvalsh(Saa / var_s)             # ascending, summing to 1
    if ev[1] < 1e-12:
        raise DegenerateError("umeyama: source points are collinear")
    U, D, Vt = np.linalg.svd(bw.T @ a)               # sum w b a^T
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0 and not allow_reflection:
        S[2, 2] = -1.0                               # the best rotation, not a reflection
    R = U @ S @ Vt
    s = float(np.sum(D * np.diag(S)) / var_s) if with_scale else 1.0
    t = mu_d - s * R @ mu_s
    return s, R, t


def umeyama_batch(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                             np.ndarray, np.ndarray]:
    """Unweighted Umeyama for M small point sets at once (RANSAC's hypotheses).

    src, dst (M, k, 3). Returns s (M,), R (M, 3, 3), t (M, 3) and ok (M,),
    False where a set is degenerate (its other outputs are then meaningless).
    """
    mu_s, mu_d = src.mean(1, keepdims=True), dst.mean(1, keepdims=True)
    a, b = src - mu_s, dst - mu_d
    var_s = np.sum(a * a, axis=(1, 2)) / src.shape[1]
    cov = np.einsum("mki,mkj->mij", b, a) / src.shape[1]
    U, D, Vt = np.linalg.svd(cov)
    sign = np.sign(np.linalg.det(U) * np.linalg.det(Vt))
    sign[sign == 0] = 1.0
    S = np.ones((len(src), 3))
    S[:, 2] = sign
    R = np.einsum("mij,mj,mjk->mik", U, S, Vt)
    s = np.sum(D * S, axis=1) / np.maximum(var_s, 1e-300)
    t = mu_d[:, 0] - s[:, None] * np.einsum("mij,mj->mi", R, mu_s[:, 0])
    # Collinear or coincident minimal sets: the second singular value of the
    # source spread vanishes.
    sv = np.linalg.svd(a, compute_uv=False)
    ok = (var_s > 1e-18) & (sv[:, 1] > 1e-6 * np.maximum(sv[:, 0], 1e-300)) & (s > 0)
    return s, R, t, ok


# ---------------------------------------------------------------- RANSAC
@dataclass
class RansacResult:
    s: float
    R: np.ndarray            # (3, 3)
    t: np.ndarray            # (3,)
    inliers: np.ndarray      # (N,) bool
    iterations: int          # hypotheses drawn

    @property
    def inlier_ratio(self) -> float:
        return float(self.inliers.mean())


THRESHOLD = 0.03   # inlier distance / object size for measured depth (models carry their own)


def ransac_similarity(src: np.ndarray, dst: np.ndarray, threshold: float = THRESHOLD,
                      confidence: float = 0.999, max_iterations: int = 2000,
                      batch: int = 32, score_points: int = 1024, seed: int = 0
                      ) -> RansacResult:
    """Robust similarity dst ~ s R src + t.

    src (N, 3) NOCS-centred points (p - 0.5), dst (N, 3) camera points.
    threshold: inlier distance as a fraction of the hypothesis' scale s (the
    object's diagonal in camera units), so it is meaningful in any unit.
    Hypotheses are minimal samples of 3 distinct points, evaluated ``batch``
    at a time; the loop stops when the confidence bound is met. The best
    hypothesis (most inliers, then smallest inlier residual) is refitted on
    its inliers, and once more on the inliers of the refit. Deterministic
    for a given seed.
    """
    src = np.asarray(src, np.float64)
    dst = np.asarray(dst, np.float64)
    n = len(src)
    if src.shape != dst.shape or src.ndim != 2 or src.shape[1] != 3:
        raise ValueError(f"ransac: src and dst must both be (N, 3), got {src.shape}, {dst.shape}")
    if n < 3:
        raise DegenerateError(f"ransac: need at least 3 correspondences, got {n}")
    if not (np.isfinite(src).all() and np.isfinite(dst).all()):
        raise DegenerateError("ransac: points hold NaN or infinite values")
    rng = np.random.default_rng(seed)
    # Hypotheses are scored on a fixed random subset of the points (the
    # inlier ratio of a subset of 1,024 estimates the whole to about 1.5 %);
    # the winner is then refitted on all of its inliers.
    sub = rng.choice(n, size=min(n, score_points), replace=False) if n > score_points \
        else np.arange(n)
    src_s, dst_s = src[sub], dst[sub]
    best = (-1, np.inf)
    best_model = None
    needed = max_iterations
    done = 0
    while done < min(needed, max_iterations):
        m = min(batch, max_iterations - done)
        idx = _distinct_triples(rng, n, m)
        s, R, t, ok = umeyama_batch(src[idx], dst[idx])
        done += m
        if not ok.any():
            continue
        s, R, t = s[ok], R[ok], t[ok]
        pred = (src_s @ R.transpose(0, 2, 1)) * s[:, None, None] + t[:, None, :]   # (M', n, 3)
        diff = pred - dst_s[None]
        err2 = np.einsum("mnk,mnk->mn", diff, diff)
        thr2 = (threshold * s[:, None]) ** 2
        inl = err2 < thr2
        count = inl.sum(1)
        resid = np.where(inl, err2 / thr2, 0).sum(1)
        k = np.lexsort((resid, -count))[0]
        if (count[k], -resid[k]) > (best[0], -best[1]):
            best = (int(count[k]), float(resid[k]))
            best_model = (s[k], R[k], t[k])
            needed = _iterations_needed(best[0] / len(sub), confidence)
    if best_model is None:
        raise DegenerateError("ransac: every minimal sample was degenerate "
                              "(points collinear or coincident)")
    s, R, t = best_model
    inliers = _inliers(src, dst, s, R, t, threshold)
    for _ in range(2):  # refit on the inliers, then on the refit's inliers
        if inliers.sum() < 3:
            break
        s, R, t = umeyama(src[inliers], dst[inliers])
        inliers = _inliers(src, dst, s, R, t, threshold)
    return RansacResult(float(s), R, t, inliers, done)


def _inliers(src, dst, s, R, t, threshold) -> np.ndarray:
    return np.linalg.norm(s * src @ R.T + t - dst, axis=1) < threshold * s


def _distinct_triples(rng: np.random.Generator, n: int, m: int) -> np.ndarray:
    """(m, 3) indices in [0, n), each row without repeats."""
    idx = rng.integers(0, n, size=(m, 3))
    while True:
        bad = (idx[:, 0] == idx[:, 1]) | (idx[:, 0] == idx[:, 2]) | (idx[:, 1] == idx[:, 2])
        if not bad.any():
            return idx
        idx[bad] = rng.integers(0, n, size=(int(bad.sum()), 3))


def _iterations_needed(inlier_ratio: float, confidence: float, sample: int = 3) -> int:
    """Hypotheses needed to draw one all-inlier sample with the given confidence."""
    p_good = inlier_ratio ** sample
    if p_good >= 1.0:
        return 1
    if p_good <= 0.0:
        return np.iinfo(np.int32).max
    return int(np.ceil(np.log(1.0 - confidence) / np.log(1.0 - p_good)))


# ---------------------------------------------------------------- the pose
@dataclass
class Pose:
    """A 7-DoF pose and size. X_cam = s * R @ (p - 0.5) + t for NOCS points p."""

    R: np.ndarray          # (3, 3) rotation, det +1
    t: np.ndarray          # (3,) translation (camera units)
    s: float               # scale = the object's diagonal in camera units
    size: np.ndarray       # (3,) box extents in camera units
    inlier_ratio: float
    n_points: int

    @property
    def T_cam_obj(self) -> np.ndarray:
        """(4, 4) [sR | t]: NOCS-centred coordinates (p - 0.5) to camera."""
        T = np.eye(4)
        T[:3, :3] = self.s * self.R
        T[:3, 3] = self.t
        return T

    @property
    def corners(self) -> np.ndarray:
        """(8, 3) corners of the posed box in the camera frame."""
        return box_corners(self.R, self.t, self.size)

    def to_json(self) -> dict:
        return {"rotation": self.R.tolist(), "translation": self.t.tolist(),
                "scale": float(self.s), "size": self.size.tolist(),
                "T_cam_obj": self.T_cam_obj.tolist(), "box_corners": self.corners.tolist(),
                "inlier_ratio": float(self.inlier_ratio), "num_points": int(self.n_points)}


def box_corners(R: np.ndarray, t: np.ndarray, size: np.ndarray) -> np.ndarray:
    """(8, 3) corners of a box of extents size (3,) centred at t, axes R (3, 3).

    Corner k has the signs of bits (x = bit 2, y = bit 1, z = bit 0).
    """
    signs = np.array([[1 if k & 4 else -1, 1 if k & 2 else -1, 1 if k & 1 else -1]
                      for k in range(8)], float)
    return (signs * (np.asarray(size) / 2)) @ np.asarray(R).T + np.asarray(t)


def estimate_pose(nocs_points: np.ndarray, cam_points: np.ndarray, threshold: float = THRESHOLD,
                  seed: int = 0, **ransac_kw) -> Pose:
    """Pose and size from NOCS points (N, 3) in [0, 1] and their camera points (N, 3).

    Size follows the NOCS protocol: 2 * max |p - 0.5| per axis over the
    inliers, times the scale.
    """
    src = np.asarray(nocs_points, np.float64) - 0.5
    res = ransac_similarity(src, cam_points, threshold=threshold, seed=seed, **ransac_kw)
    size = 2 * np.abs(src[res.inliers]).max(axis=0) * res.s
    return Pose(res.R, res.t, res.s, size, res.inlier_ratio, len(src))


def correspondences(nocs: np.ndarray, mask: np.ndarray, depth: np.ndarray, K: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """NOCS points (N, 3) and camera points (N, 3) of the object pixels with depth.

    nocs (H, W, 3) in [0, 1]; mask (H, W) bool; depth (H, W) z-depth (0 = none);
    K (3, 3). Pixels with non-finite values are left out.
    """
    from .camera import backproject

    valid = mask & np.isfinite(depth) & (depth > 0) & np.isfinite(nocs).all(-1) \
        & (nocs.max(-1) > 0)
    cam = backproject(np.where(valid, depth, 0.0), K)
    return nocs[valid].astype(np.float64), cam[valid]


def rescale(pose: Pose, diagonal: float) -> Pose:
    """The pose with the object's diagonal set to ``diagonal`` (a known object size).

    Without measured depth, depth and so translation are known up to a scale
    along the viewing rays: fixing the size fixes both.
    """
    f = diagonal / pose.s
    return Pose(pose.R, pose.t * f, diagonal, pose.size * f, pose.inlier_ratio, pose.n_points)
