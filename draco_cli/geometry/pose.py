"""7-DoF pose and size from NOCS correspondences: Umeyama and RANSAC.

Model (docs/CONVENTIONS.md): X_cam = s * R @ (p - 0.5) + t for a NOCS point p, with
s the object's bounding-box diagonal in camera units. Column vectors
throughout (pytorch3d's alignment uses row vectors; ours do not).

Unlike the NOCS reference code, the RANSAC here samples minimal sets
without replacement, uses an inlier threshold relative to the hypothesis'
own object size, stops early by the standard confidence bound, and refits on
the inliers; see docs/CONVENTIONS.md for the defects this avoids. By default
(lo=True, issue 13) it is a locally optimised MSAC: truncated-quadratic
scores, every new best refined, the best distinct hypotheses refined on all
points with a shrinking inlier distance that ends at a floor adapted to the
residuals (ransac_similarity's docstring); lo=False is the method before.
The other local optima come back with their scores, and a pose is ambiguous
when one of them far from the best scores nearly as well (Pose.ambiguous).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .boxes import box_corners
from ..conventions import NOCS_CENTRE, valid_nocs
from ..errors import DracoError


class DegenerateError(DracoError):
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
    threshold: float = float("nan")   # inlier distance used for ``inliers`` (fraction of s)
    score: float = float("nan")       # MSAC score on all points (higher is better)
    alternatives: list = field(default_factory=list)
    # ^ other local optima [(score, s, R, t)], best first (lo=True only)

    @property
    def inlier_ratio(self) -> float:
        return float(self.inliers.mean())


THRESHOLD = 0.03   # inlier distance / object size for measured depth (models carry their own)

# Local optimisation (lo=True). Residual distances of 3-D Gaussian noise of
# sigma per axis follow sigma * chi(3): median 1.5382 sigma, 99 % below 3.3682 sigma.
_CHI3_MEDIAN, _CHI3_Q99 = 1.5382, 3.3682
# The adapted inlier distance stays within these x threshold. ADAPTIVE halves the
# rotation error on synthetic noisy correspondences, but on the models' predicted
# maps (fresh renders, not the test split) it cost pose mAP (car 78.3 -> 74.9 at
# 30 deg, 15 cm): the default keeps the distance fixed (docs/RESULTS.md, issue 13).
ADAPTIVE = (0.5, 2.5)
LO_RANGE = (1.0, 1.0)
LO_CANDIDATES = 4          # distinct hypotheses (rotations > LO_DISTINCT_DEG apart) refined
LO_DISTINCT_DEG = 10.0
LO_MIN_SCORE = 0.5         # ... whose subset score is at least this x the best's
# Refined on all points: subset scores within this x the best. Not 0.9: on a 1,024-point
# subset two equally supported poses differ by up to ~20 % (sampling), and the one the
# subset happens to favour would hide the other (issue 13, the ambiguity report).
LO_NEAR = 0.75
LO_POOL = 64               # best raw hypotheses kept to choose the candidates from
# A pose is ambiguous when another local optimum, more than AMBIGUOUS_DEG from the best,
# scores at least AMBIGUOUS_RATIO x the best's score on all points: which of the two
# wins is then down to noise in the maps, not to evidence.
AMBIGUOUS_DEG = 30.0
AMBIGUOUS_RATIO = 0.9


def ransac_similarity(src: np.ndarray, dst: np.ndarray, threshold: float = THRESHOLD,
                      confidence: float = 0.999, max_iterations: int = 2000,
                      batch: int = 32, score_points: int = 1024, seed: int = 0,
                      lo: bool = True, adapt: tuple[float, float] = LO_RANGE
                      ) -> RansacResult:
    """Robust similarity dst ~ s R src + t.

    src (N, 3) NOCS-centred points (p - 0.5), dst (N, 3) camera points.
    threshold: inlier distance as a fraction of the hypothesis' scale s (the
    object's diagonal in camera units), so it is meaningful in any unit.
    Hypotheses are minimal samples of 3 distinct points, evaluated ``batch``
    at a time on a fixed random subset of ``score_points``; the loop stops
    when the confidence bound (on the inlier ratio at ``threshold``) is met.

    lo=False (the method before issue 13): hypotheses are ranked by inlier
    count (ties by the inliers' residual); the best is refitted on its
    inliers, and once more on the inliers of the refit.

    lo=True (LO-RANSAC / MSAC): hypotheses are ranked by the truncated
    quadratic score sum(max(0, 1 - d^2 / T^2)), T = threshold * s. The best
    few distinct ones (rotations more than 10 deg apart, and the best one more
    than AMBIGUOUS_DEG from the first, so that a rival mode is not crowded out)
    are refined on the scoring subset, those within LO_NEAR of the best then on
    all points: Umeyama on the inliers within a distance that starts at
    2.5 x threshold and shrinks by 0.75 a round down to a floor set by the
    residuals of the current fit (3.37 robust sigma, the 99 % point of
    Gaussian noise; sigma from the median residual), clamped to 0.5-2.5 x
    threshold, until the inlier set is stable. The refined candidate with the
    best score on all points wins, so the result is the local optimum of a
    smooth score, not whichever minimal sample happened to be drawn.
    ``inliers`` are then those within the adapted distance (``threshold`` of
    the result). Deterministic for a given seed. Raises DegenerateError when
    the points cannot determine a similarity, including when no 3 of them
    agree with any hypothesis.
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
    if not (np.isfinite(threshold) and threshold > 0):
        raise ValueError(f"ransac: threshold must be positive, got {threshold}")
    if lo and not (0 < adapt[0] <= adapt[1] and np.isfinite(adapt[1])):
        raise ValueError(f"ransac: adapt must be (low, high) with 0 < low <= high, got {adapt}")
    rng = np.random.default_rng(seed)
    # Hypotheses are scored on a fixed random subset of the points (the
    # inlier ratio of a subset of 1,024 estimates the whole to about 1.5 %);
    # the winner is then refitted on all of its inliers.
    sub = rng.choice(n, size=min(n, score_points), replace=False) if n > score_points \
        else np.arange(n)
    src_s, dst_s = src[sub], dst[sub]
    best = (-1, np.inf)
    best_model = None
    pool: list[tuple[float, float, np.ndarray, np.ndarray]] = []   # lo: (score, s, R, t)
    best_raw, best_ratio = -np.inf, 0.0
    needed = max_iterations
    done = 0
    with np.errstate(over="ignore", invalid="ignore"):
        while done < min(needed, max_iterations):
            m = min(batch, max_iterations - done)
            idx = _distinct_triples(rng, n, m)
            s, R, t, ok = umeyama_batch(src[idx], dst[idx])
            done += m
            ok &= np.isfinite(s) & np.isfinite(t).all(1) & np.isfinite(R).all((1, 2))
            if not ok.any():
                continue
            s, R, t = s[ok], R[ok], t[ok]
            pred = (src_s @ R.transpose(0, 2, 1)) * s[:, None, None] + t[:, None, :]
            diff = pred - dst_s[None]
            err2 = np.einsum("mnk,mnk->mn", diff, diff)
            thr2 = (threshold * s[:, None]) ** 2
            inl = err2 < thr2
            count = inl.sum(1)
            if lo:
                score = np.maximum(0.0, 1.0 - err2 / thr2).sum(1)
                score = np.where(np.isfinite(score), score, 0.0)
                keep = np.argsort(-score, kind="stable")[:LO_POOL]
                pool += [(float(score[k]), float(s[k]), R[k], t[k], None) for k in keep]
                k = keep[0]
                ratio = count[k] / len(sub)
                if score[k] > best_raw:
                    # A new best: refine it on the scoring subset (LO-RANSAC). Its
                    # inliers at ``threshold`` (not the adapted distance, which a wrong
                    # fit inflates) set the stopping bound; it joins the pool.
                    best_raw = float(score[k])
                    out = _local_optimisation(src_s, dst_s, s[k], R[k], t[k], threshold,
                                              adapt, rounds=6)
                    if out is not None:
                        s2, R2, t2, _, T2, d2 = out
                        pool.append((_msac_score(d2, threshold * s2), s2, R2, t2,
                                     T2 / threshold))
                        ratio = max(ratio, float(np.mean(d2 < (threshold * s2) ** 2)))
                pool.sort(key=lambda h: -h[0])
                del pool[LO_POOL:]
                if ratio > best_ratio:
                    best_ratio = ratio
                    needed = _iterations_needed(ratio, confidence)
                continue
            resid = np.where(inl, err2 / thr2, 0).sum(1)
            k = np.lexsort((resid, -count))[0]
            if (count[k], -resid[k]) > (best[0], -best[1]):
                best = (int(count[k]), float(resid[k]))
                best_model = (s[k], R[k], t[k])
                needed = _iterations_needed(best[0] / len(sub), confidence)
    if best_model is None and not pool:
        raise DegenerateError("ransac: every minimal sample was degenerate "
                              "(points collinear or coincident)")
    if lo:
        return _lo_finish(src, dst, sub, pool, threshold, adapt, done)
    s, R, t = best_model
    inliers = _inliers(src, dst, s, R, t, threshold)
    for _ in range(2):  # refit on the inliers, then on the refit's inliers
        if inliers.sum() < 3:
            break
        s, R, t = umeyama(src[inliers], dst[inliers])
        inliers = _inliers(src, dst, s, R, t, threshold)
    if inliers.sum() < 3:
        raise DegenerateError(f"ransac: no hypothesis has 3 correspondences within the "
                              f"inlier distance ({threshold:g} of the object size)")
    return RansacResult(float(s), R, t, inliers, done, threshold)


def _rotation_angle_deg(Ra: np.ndarray, Rb: np.ndarray) -> float:
    c = (np.trace(Ra.T @ Rb) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def _msac_score(d2: np.ndarray, T: float) -> float:
    """Truncated quadratic score sum(max(0, 1 - d^2 / T^2)) (higher is better)."""
    return float(np.maximum(0.0, 1.0 - d2 / (T * T)).sum())


def _residual2(src, dst, s, R, t) -> np.ndarray:
    diff = s * src @ R.T + t - dst
    return np.einsum("nk,nk->n", diff, diff)


def _adapted_threshold(d2: np.ndarray, s: float, threshold: float,
                       adapt: tuple[float, float]) -> float:
    """Inlier distance (fraction of s) from the residuals d2 of a fit: 3.37 robust sigmas
    (sigma from the median residual within the widest allowed distance), clamped to
    adapt x threshold."""
    lo, hi = adapt[0] * threshold, adapt[1] * threshold
    if lo == hi:
        return lo
    near = d2[d2 < (hi * s) ** 2]
    if len(near) < 3:
        return hi
    sigma = np.sqrt(np.median(near)) / _CHI3_MEDIAN
    return float(np.clip(_CHI3_Q99 * sigma / s, lo, hi))


def _fit(src: np.ndarray, dst: np.ndarray):
    """umeyama() without its input checks (the refinement's inner loop, finite points):
    (s, R, t), or None where degenerate."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    a, b = src - mu_s, dst - mu_d
    Saa = a.T @ a
    var_s = float(np.trace(Saa))
    if not var_s > 1e-24 * len(src) or not float(np.einsum("nk,nk->", b, b)) > 1e-24 * len(src):
        return None
    if np.linalg.eigvalsh(Saa / var_s)[1] < 1e-12:
        return None
    U, D, Vt = np.linalg.svd(b.T @ a)
    d = 1.0 if np.linalg.det(U) * np.linalg.det(Vt) >= 0 else -1.0
    R = (U * [1.0, 1.0, d]) @ Vt
    s = float((D[0] + D[1] + d * D[2]) / var_s)
    if not (np.isfinite(s) and s > 0):
        return None
    return s, R, mu_d - s * R @ mu_s


def _local_optimisation(src, dst, s, R, t, threshold, adapt, rounds: int = 12,
                        start: float | None = None):
    """Refine one hypothesis: Umeyama on the inliers within a distance that starts at
    ``start`` (default adapt[1]) x threshold and shrinks by 0.75 a round to the floor
    adapted to the current fit's residuals, then repeats at the floor until the inlier
    set is stable (fewer than 0.2 % of the points change). Returns (s, R, t, inliers,
    adapted threshold, squared residuals) or None when no fit on 3 or more inliers."""
    T = (adapt[1] if start is None else start) * threshold
    prev = None
    fitted = False
    tol = max(1, len(src) // 500)
    for _ in range(rounds):
        d2 = _residual2(src, dst, s, R, t)
        if fitted:
            floor = _adapted_threshold(d2, s, threshold, adapt)
            T = max(floor, 0.75 * T)
        inl = d2 < (T * s) ** 2
        if prev is not None and T == floor and np.count_nonzero(inl != prev) < tol:
            break
        if inl.sum() < 3:
            break
        fit = _fit(src[inl], dst[inl])
        if fit is None:
            break
        s, R, t = fit
        prev, fitted = inl, True
    if not fitted:
        return None
    d2 = _residual2(src, dst, s, R, t)
    T = _adapted_threshold(d2, s, threshold, adapt)
    return s, R, t, d2 < (T * s) ** 2, T, d2


def _lo_finish(src, dst, sub, pool, threshold, adapt, done) -> RansacResult:
    """Local optimisation of the best distinct hypotheses of the pool, first on the
    scoring subset ``sub``, then on all points for those within LO_NEAR of the best
    subset score; the best score on all points (truncated quadratic at ``threshold``,
    each candidate's own scale) wins."""
    cands = []
    for h in pool:                                   # best raw score first
        if len(cands) == LO_CANDIDATES or h[0] < LO_MIN_SCORE * pool[0][0]:
            break
        if all(_rotation_angle_deg(h[2], c[2]) > LO_DISTINCT_DEG for c in cands):
            cands.append(h)
    # Near variants of one basin can fill every slot: the best hypothesis far from the
    # first (a rival mode, e.g. front/back) is refined too, so an ambiguity is seen.
    if cands and all(_rotation_angle_deg(c[2], cands[0][2]) <= AMBIGUOUS_DEG for c in cands):
        far = next((h for h in pool if h[0] >= LO_MIN_SCORE * pool[0][0]
                    and _rotation_angle_deg(h[2], cands[0][2]) > AMBIGUOUS_DEG), None)
        if far is not None:
            cands.append(far)
    whole = len(sub) == len(src)
    stage = []
    for _, s, R, t, start in cands:      # start: where a refined hypothesis stopped
        out = _local_optimisation(src[sub], dst[sub], s, R, t, threshold, adapt,
                                  start=start)
        if out is not None and out[3].sum() >= 3:
            stage.append((_msac_score(out[5], threshold * out[0]), out))
    if not whole and stage:
        top = max(sc for sc, _ in stage)
        refined = []
        for sc, (s, R, t, _, T, _) in stage:
            if sc < LO_NEAR * top:
                continue
            out = _local_optimisation(src, dst, s, R, t, threshold, adapt,
                                      start=T / threshold)
            if out is not None and out[3].sum() >= 3:
                refined.append((_msac_score(out[5], threshold * out[0]), out))
        stage = refined
    if not stage:
        raise DegenerateError(f"ransac: no hypothesis has 3 correspondences within the "
                              f"inlier distance ({threshold:g} of the object size)")
    stage.sort(key=lambda r: -r[0])
    score, (s, R, t, inl, T, _) = stage[0]
    alts = []
    for sc, out in stage[1:]:                        # distinct local optima only
        if all(_rotation_angle_deg(out[1], a[2]) > LO_DISTINCT_DEG for a in [(0, s, R)] + alts):
            alts.append((float(sc), float(out[0]), out[1], out[2]))
    return RansacResult(float(s), R, t, inl, done, float(T), float(score), alts)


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
class PoseAlternative:
    """Another local optimum of the RANSAC score: a pose the maps also support."""

    R: np.ndarray
    t: np.ndarray
    s: float
    size: np.ndarray
    score: float              # as Pose.score
    angle_to_best_deg: float  # rotation angle between this R and the best pose's

    def to_json(self) -> dict:
        return {"rotation": self.R.tolist(), "translation": self.t.tolist(),
                "scale": float(self.s), "size": self.size.tolist(), "score": self.score,
                "angle_to_best_deg": self.angle_to_best_deg}


@dataclass
class Pose:
    """A 7-DoF pose and size. X_cam = s * R @ (p - 0.5) + t for NOCS points p."""

    R: np.ndarray          # (3, 3) rotation, det +1
    t: np.ndarray          # (3,) translation (camera units)
    s: float               # scale = the object's diagonal in camera units
    size: np.ndarray       # (3,) box extents in camera units
    inlier_ratio: float
    n_points: int
    # MSAC score on all points per point, in [0, 1] (1: every point on the pose exactly;
    # NaN for lo=False), and the other local optima found, best first.
    score: float = float("nan")
    alternatives: list[PoseAlternative] = field(default_factory=list)

    @property
    def ambiguous(self) -> bool:
        """Another optimum more than AMBIGUOUS_DEG away scores >= AMBIGUOUS_RATIO x this."""
        return any(a.angle_to_best_deg > AMBIGUOUS_DEG and a.score >= AMBIGUOUS_RATIO * self.score
                   for a in self.alternatives)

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
                "inlier_ratio": float(self.inlier_ratio), "num_points": int(self.n_points),
                "score": float(self.score) if np.isfinite(self.score) else None,
                "ambiguous": self.ambiguous,
                "alternatives": [a.to_json() for a in self.alternatives]}


def estimate_pose(nocs_points: np.ndarray, cam_points: np.ndarray, threshold: float = THRESHOLD,
                  seed: int = 0, **ransac_kw) -> Pose:
    """Pose and size from NOCS points (N, 3) in [0, 1] and their camera points (N, 3).

    Size follows the NOCS protocol: 2 * max |p - 0.5| per axis over the
    inliers, times the scale. ``score`` is the MSAC score per point; ``alternatives``
    the other local optima (rotations > LO_DISTINCT_DEG apart), and ``ambiguous`` says
    whether one of them, more than AMBIGUOUS_DEG away, scores AMBIGUOUS_RATIO x the best
    or more. ransac_kw go to ransac_similarity (e.g. lo=False for the method before
    issue 13). Raises DegenerateError (a ValueError)
    when the points determine no pose: too few, collinear, coincident, or no
    3 of them agreeing with any hypothesis.
    """
    src = np.asarray(nocs_points, np.float64) - NOCS_CENTRE
    dst = np.asarray(cam_points, np.float64)
    res = ransac_similarity(src, dst, threshold=threshold, seed=seed, **ransac_kw)
    if res.inliers.sum() < 3:     # ransac_similarity guarantees 3; kept as a guard
        raise DegenerateError("pose: fewer than 3 inliers")
    size = 2 * np.abs(src[res.inliers]).max(axis=0) * res.s
    if not (np.isfinite(res.s) and res.s > 0 and np.isfinite(res.R).all()
            and np.isfinite(res.t).all() and np.isfinite(size).all()):
        raise DegenerateError("pose: the fit is not finite (points too far apart or "
                              "too close together for double precision)")
    alts = []
    for score, s, R, t in res.alternatives:
        # Each optimum's size from its own inliers at the result's inlier distance.
        inl = _residual2(src, dst, s, R, t) < (res.threshold * s) ** 2
        if inl.sum() >= 3:
            alts.append(PoseAlternative(R, t, s, 2 * np.abs(src[inl]).max(axis=0) * s,
                                        score / len(src), _rotation_angle_deg(res.R, R)))
    return Pose(res.R, res.t, res.s, size, res.inlier_ratio, len(src), res.score / len(src),
                alts)


def correspondences(nocs: np.ndarray, mask: np.ndarray, depth: np.ndarray, K: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """NOCS points (N, 3) and camera points (N, 3) of the object pixels with depth.

    nocs (H, W, 3) in [0, 1]; mask (H, W) bool; depth (H, W) z-depth (0 = none);
    K (3, 3). Pixels with non-finite values are left out.
    """
    from .camera import backproject

    valid = mask & np.isfinite(depth) & (depth > 0) & np.isfinite(nocs).all(-1) \
        & valid_nocs(nocs)
    cam = backproject(np.where(valid, depth, 0.0), K)
    return nocs[valid].astype(np.float64), cam[valid]


def rescale(pose: Pose, diagonal: float) -> Pose:
    """The pose with the object's diagonal set to ``diagonal`` (a known object size).

    Without measured depth, depth and so translation are known up to a scale
    along the viewing rays: fixing the size fixes both.
    """
    f = diagonal / pose.s
    alts = [PoseAlternative(a.R, a.t * diagonal / a.s, diagonal, a.size * diagonal / a.s,
                            a.score, a.angle_to_best_deg) for a in pose.alternatives]
    return Pose(pose.R, pose.t * f, diagonal, pose.size * f, pose.inlier_ratio, pose.n_points,
                pose.score, alts)
