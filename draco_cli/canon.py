"""T_cano and N_depth: from C3DPO's canonical keypoints and predicted depth to a NOCS map.

Per view (the paper's way, mode "view"): back-project the visible keypoints
through the predicted depth; a similarity (Umeyama) from C3DPO's
camera-frame keypoints Y = R X to those points gives scale and translation;
C3DPO's R^T rotates into its canonical frame; the canonical keypoints'
largest extent maps to 0.85 of the NOCS cube, centred at 0.5.

Per instance (mode "instance", our default, see docs/RESULTS.md): the camera
poses make every view's canonical rotation a statement about one
world-to-canonical rotation; a robust mean of them is used for all views,
and scale and centre come from the bounding box of all views' back-projected
predicted surfaces in that frame, the same normalisation as NOCS (box
diagonal 1, box centre 0.5). Views then agree by construction.

Every map here is a cam-to-NOCS similarity M (4, 4): nocs = M[:3, :3] @ p + M[:3, 3].
Only predicted depth, masks, keypoints and camera poses enter: no ground truth.
"""
from __future__ import annotations

import numpy as np

from .geometry.camera import backproject
from .conventions import NOCS_CENTRE, NOCS_FILL
from .geometry.pose import DegenerateError, umeyama


def keypoint_points(keypoints: np.ndarray, depth: np.ndarray, K: np.ndarray,
                    mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Camera-frame points (K, 3) of keypoints (K, 3) [u, v, visible] through depth (H, W),
    read at the nearest pixel, and which are usable (K,): visible, inside, depth > 0 and,
    with the object mask (H, W), on it (a keypoint on a thin part, a wing tip, rounds
    to a background pixel whose predicted depth is not the object's)."""
    h, w = depth.shape
    u = np.rint(keypoints[:, 0]).astype(int)
    v = np.rint(keypoints[:, 1]).astype(int)
    ok = (keypoints[:, 2] > 0) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
    if mask is not None:
        ok[ok] &= mask[v[ok], u[ok]]
    z = np.zeros(len(keypoints))
    z[ok] = depth[v[ok], u[ok]]
    ok &= z > 0
    pts = np.stack([(keypoints[:, 0] - K[0, 2]) / K[0, 0] * z,
                    (keypoints[:, 1] - K[1, 2]) / K[1, 1] * z, z], -1)
    return pts, ok


def view_alignment(Y: np.ndarray, P: np.ndarray, ok: np.ndarray, max_residual: float = 0.15
                   ) -> tuple[float, np.ndarray, np.ndarray] | None:
    """Similarity P ~ s A Y + t over usable keypoints, or None when it fails.

    Y (K, 3) C3DPO's camera-frame keypoints; P (K, 3) back-projected ones.
    Fails with fewer than 4 usable keypoints, a degenerate set, or an RMS
    residual above max_residual times the keypoints' RMS radius.
    """
    if ok.sum() < 4:
        return None
    try:
        a = umeyama(Y[ok], P[ok])
    except DegenerateError:
        return None
    return a if relative_residual(Y[ok], P[ok], a) <= max_residual else None


def relative_residual(Y: np.ndarray, P: np.ndarray, alignment) -> float:
    """RMS of P - (s A Y + t) over P's RMS radius; Y, P (N, 3)."""
    s, A, t = alignment
    res = P - (s * Y @ A.T + t)
    radius = np.sqrt(((P - P.mean(0)) ** 2).sum(1).mean())
    return float(np.sqrt((res ** 2).sum(1).mean()) / max(radius, 1e-12))


def view_t_cano(X: np.ndarray, R: np.ndarray, alignment) -> np.ndarray:
    """The paper's per-view cam-to-NOCS similarity (4, 4).

    X (K, 3) canonical keypoints, R (3, 3) C3DPO's rotation (Y = X R^T),
    alignment (s, A, t) from view_alignment.
    """
    s, A, t = alignment
    extent = float((X.max(0) - X.min(0)).max())
    c = NOCS_FILL / extent
    L = c * R.T @ A.T / s                     # p -> c R^T A^T (p - t) / s
    M = np.eye(4)
    M[:3, :3] = L
    M[:3, 3] = NOCS_CENTRE - L @ t
    return M


def rotation_mean(Rs: np.ndarray, iterations: int = 3, outlier_deg: float = 30.0
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Robust chordal mean of rotations (N, 3, 3): the projection of their sum onto SO(3),
    recomputed without those further than outlier_deg. Returns R (3, 3), inliers (N,)."""
    keep = np.ones(len(Rs), bool)
    for _ in range(iterations):
        U, _, Vt = np.linalg.svd(Rs[keep].sum(0))
        S = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
        mean = U @ S @ Vt
        cos = (np.einsum("nij,ij->n", Rs, mean) - 1) / 2
        new = np.degrees(np.arccos(np.clip(cos, -1, 1))) < outlier_deg
        if new.sum() < max(1, len(Rs) // 4) or (new == keep).all():
            break
        keep = new
    return mean, keep


def fixed_rotation_fit(src: np.ndarray, dst: np.ndarray) -> tuple[float, np.ndarray]:
    """Scale and translation (s, t) minimising |s src + t - dst|^2 for rotated points
    src, dst (N, 3), N >= 2 (the rotation is already applied to src)."""
    a, b = src - src.mean(0), dst - dst.mean(0)
    s = float((a * b).sum() / max((a * a).sum(), 1e-12))
    return s, dst.mean(0) - s * src.mean(0)


def instance_t_cano(Rc: np.ndarray, ok: np.ndarray, T_world_cam: np.ndarray,
                    depths: np.ndarray, masks: np.ndarray, K: np.ndarray,
                    keypoints: tuple[np.ndarray, np.ndarray] | None = None,
                    shape: np.ndarray | None = None, percentile: float = 0.5
                    ) -> tuple[np.ndarray, np.ndarray, dict]:
    """Per-view cam-to-NOCS similarities (V, 4, 4) that agree across an instance's views.

    Rc (V, 3, 3) each view's cam-to-canonical rotation (C3DPO R^T A^T), ok (V,)
    which views aligned; T_world_cam (V, 4, 4); depths (V, H, W) predicted;
    masks (V, H, W); K (3, 3). The rotation is the robust mean over views (via
    the camera poses). Scale and translation: rigid through the poses, or, with
    keypoints = (P (V, K, 3) back-projected, usable (V, K)) and the instance's
    canonical keypoint shape (K, 3), fitted per view so that each view's own
    depth scale error is absorbed (object-centric depth is only relative). The
    box of all views' surface points in the result (clipped at the percentile
    on each side, against stray depth) sets the NOCS scale and centre.
    Returns M (V, 4, 4), valid (V,) and stats. Raises DegenerateError when no
    view aligned.
    """
    if not ok.any():
        raise DegenerateError("no view of the instance aligned")
    Rw = Rc @ T_world_cam[:, :3, :3].transpose(0, 2, 1)     # world -> canonical, per view
    Q, inl = rotation_mean(Rw[ok])
    V = len(T_world_cam)
    L = np.zeros((V, 4, 4))                                 # cam -> canonical (unnormalised)
    L[:, 3, 3] = 1
    valid = np.ones(V, bool)
    for v, T in enumerate(T_world_cam):
        Rv = Q @ T[:3, :3]
        if keypoints is None:
            L[v, :3, :3], L[v, :3, 3] = Rv, Q @ T[:3, 3]
            continue
        P, use = keypoints[0][v], keypoints[1][v]
        if use.sum() < 4:
            valid[v] = False
            continue
        s, t = fixed_rotation_fit(P[use] @ Rv.T, shape[use])
        valid[v] = s > 0
        L[v, :3, :3], L[v, :3, 3] = s * Rv, t
    if not valid.any():
        raise DegenerateError("no view of the instance has enough keypoints with depth")
    pts = []
    for v in np.flatnonzero(valid):
        d, m = depths[v], masks[v]
        p = backproject(np.where(m, d, 0.0), K)[m & (d > 0)]
        pts.append(p[:: max(1, len(p) // 2000)] @ L[v, :3, :3].T + L[v, :3, 3])
    cw = np.concatenate(pts)
    lo, hi = np.percentile(cw, percentile, 0), np.percentile(cw, 100 - percentile, 0)
    diag = float(np.linalg.norm(hi - lo))
    N = np.eye(4)                                           # canonical -> NOCS
    N[:3, :3] /= diag
    N[:3, 3] = NOCS_CENTRE - (lo + hi) / 2 / diag
    M = N[None] @ L
    M[~valid] = np.nan
    info = {"views_aligned": int(ok.sum()), "views_in_mean": int(inl.sum()),
            "views_valid": int(valid.sum()), "diagonal": diag}
    return M, valid, info


def n_depth(M: np.ndarray, depth: np.ndarray, mask: np.ndarray, K: np.ndarray) -> np.ndarray:
    """N_depth (H, W, 3): the masked back-projected depth mapped by cam-to-NOCS M (4, 4);
    0 outside the mask or where depth <= 0."""
    valid = mask & (depth > 0)
    p = backproject(np.where(valid, depth, 0.0), K)
    out = p @ M[:3, :3].T + M[:3, 3]
    return np.where(valid[..., None], out, 0.0)
