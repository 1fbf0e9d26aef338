"""Metrics of the NOCS protocol and of the paper: pose errors, 3D IoU, AP, Chamfer.

The 3D IoU here is exact for two boxes in any orientation (convex
polyhedron clipping), unlike the reference NOCS code, which takes box
extents over the wrong axis (docs/CONVENTIONS.md).
"""
from __future__ import annotations

import numpy as np

# NOCS protocol thresholds (degrees, scene units where 1 cm = 0.01, IoU).
DEGREES = (5.0, 10.0, 15.0, 30.0)
CENTIMETRES = (5.0, 10.0, 15.0)
IOUS = (0.25, 0.50, 0.75)


# ---------------------------------------------------------------- pose errors
def rotation_error_deg(R1: np.ndarray, R2: np.ndarray, symmetric_axis: int | None = None
                       ) -> float:
    """Angle in degrees between rotations R1, R2 (3, 3) (scale already removed).

    With ``symmetric_axis`` (e.g. 1 = y for bottles, cans, bowls) the angle
    between that axis rotated by each, so a spin about it costs nothing.
    """
    R1, R2 = np.asarray(R1, float), np.asarray(R2, float)
    if symmetric_axis is not None:
        a, b = R1[:, symmetric_axis], R2[:, symmetric_axis]
        c = np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b))
    else:
        c = (np.trace(R1 @ R2.T) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def translation_error(t1: np.ndarray, t2: np.ndarray) -> float:
    """Euclidean distance between translations (in their units)."""
    return float(np.linalg.norm(np.asarray(t1, float) - np.asarray(t2, float)))


def scale_error(s1: float, s2: float) -> float:
    """Relative scale error |s1 - s2| / s2."""
    return float(abs(s1 - s2) / abs(s2))


# ---------------------------------------------------------------- 3D IoU
def _box_faces(R: np.ndarray, t: np.ndarray, size: np.ndarray) -> list[np.ndarray]:
    """The 6 faces of a posed box as (4, 3) polygons (in order around each face)."""
    h = np.asarray(size, float) / 2
    faces = []
    for axis in range(3):
        u, v = [k for k in range(3) if k != axis]
        for sign in (-1.0, 1.0):
            quad = []
            for du, dv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = np.zeros(3)
                p[axis], p[u], p[v] = sign * h[axis], du * h[u], dv * h[v]
                quad.append(p)
            faces.append(np.array(quad) @ np.asarray(R, float).T + t)
    return faces


def _box_planes(R: np.ndarray, t: np.ndarray, size: np.ndarray) -> list[tuple[np.ndarray, float]]:
    """The box as 6 half-spaces n . x <= c."""
    R = np.asarray(R, float)
    h = np.asarray(size, float) / 2
    planes = []
    for axis in range(3):
        n = R[:, axis]
        planes.append((n, float(n @ t + h[axis])))
        planes.append((-n, float(-n @ t + h[axis])))
    return planes


def _clip(faces: list[np.ndarray], n: np.ndarray, c: float) -> list[np.ndarray]:
    """Clip a convex polyhedron (list of face polygons) by n . x <= c."""
    out, cut = [], []
    eps = 1e-12
    for poly in faces:
        d = poly @ n - c
        kept = []
        for i in range(len(poly)):
            p, q, dp, dq = poly[i], poly[(i + 1) % len(poly)], d[i], d[(i + 1) % len(poly)]
            if dp <= eps:
                kept.append(p)
            if (dp <= eps) != (dq <= eps):
                x = p + (q - p) * (dp / (dp - dq))
                kept.append(x)
                cut.append(x)
        if len(kept) >= 3:
            out.append(np.array(kept))
    if len(cut) >= 3:  # the cap: the cut points, ordered around their centroid
        pts = np.unique(np.round(np.array(cut), 12), axis=0)
        if len(pts) >= 3:
            centre = pts.mean(0)
            a = pts[0] - centre
            if np.linalg.norm(a) > eps:
                a /= np.linalg.norm(a)
                b = np.cross(n / np.linalg.norm(n), a)
                ang = np.arctan2((pts - centre) @ b, (pts - centre) @ a)
                out.append(pts[np.argsort(ang)])
    return out


def _volume(faces: list[np.ndarray]) -> float:
    """Volume of a convex polyhedron: pyramids from an interior point to each face."""
    if len(faces) < 4:
        return 0.0
    inside = np.concatenate(faces).mean(0)
    vol = 0.0
    for poly in faces:
        cross = np.zeros(3)
        for i in range(len(poly)):
            cross += np.cross(poly[i], poly[(i + 1) % len(poly)])
        area = np.linalg.norm(cross) / 2
        if area <= 0:
            continue
        normal = cross / (2 * area)
        vol += area * abs(normal @ (poly[0] - inside)) / 3
    return float(vol)


def iou_3d(R1: np.ndarray, t1: np.ndarray, size1: np.ndarray,
           R2: np.ndarray, t2: np.ndarray, size2: np.ndarray) -> float:
    """Exact IoU of two boxes, each given by rotation (3, 3), centre (3,) and extents (3,)."""
    v1, v2 = float(np.prod(size1)), float(np.prod(size2))
    if v1 <= 0 or v2 <= 0:
        return 0.0
    faces = _box_faces(R1, t1, size1)
    for n, c in _box_planes(R2, np.asarray(t2, float), size2):
        faces = _clip(faces, n, c)
        if not faces:
            return 0.0
    inter = min(_volume(faces), v1, v2)
    return inter / (v1 + v2 - inter)


# ---------------------------------------------------------------- AP
def average_precision(scores: np.ndarray, true_positive: np.ndarray, n_ground_truth: int
                      ) -> float:
    """VOC all-point interpolated AP of detections (scores (N,), tp (N,) bool)."""
    if n_ground_truth <= 0:
        return float("nan")
    order = np.argsort(-np.asarray(scores, float), kind="stable")
    tp = np.asarray(true_positive, bool)[order]
    ctp, cfp = np.cumsum(tp), np.cumsum(~tp)
    recall = ctp / n_ground_truth
    precision = ctp / np.maximum(ctp + cfp, 1)
    mrec = np.concatenate([[0.0], recall, [1.0]])
    mpre = np.concatenate([[0.0], precision, [0.0]])
    mpre = np.maximum.accumulate(mpre[::-1])[::-1]       # precision envelope
    i = np.flatnonzero(mrec[1:] != mrec[:-1])
    return float(np.sum((mrec[i + 1] - mrec[i]) * mpre[i + 1]))


def greedy_match(scores: np.ndarray, ok: np.ndarray, cost: np.ndarray) -> np.ndarray:
    """Greedy matching of one image's predictions to its ground truths.

    scores (P,); ok (P, G) bool: pairs that satisfy the thresholds; cost
    (P, G): which acceptable ground truth a prediction prefers (smallest).
    Predictions are taken by descending score; each takes the cheapest free
    acceptable ground truth. Returns tp (P,) bool.
    """
    tp = np.zeros(len(scores), bool)
    free = np.ones(ok.shape[1], bool)
    for p in np.argsort(-np.asarray(scores, float), kind="stable"):
        cand = np.flatnonzero(ok[p] & free)
        if len(cand):
            g = cand[np.argmin(cost[p, cand])]
            free[g] = False
            tp[p] = True
    return tp


def pose_map(images: list[dict], degrees=DEGREES, centimetres=CENTIMETRES, ious=IOUS,
             symmetric_axis: int | None = None, cm: float = 0.01) -> dict:
    """mAP of the NOCS protocol over images.

    Each image: {"pred": [{"R", "t", "size", "score"}, ...], "gt": [{"R", "t", "size"}]}.
    Returns {"iou": {thr: AP}, "pose": {(deg, cm): AP}, "deg": {deg: AP}, "cm": {cm: AP}}
    (AP in [0, 1]); ``cm`` is one centimetre in scene units.
    """
    n_gt = sum(len(im["gt"]) for im in images)
    per = []
    for im in images:
        P, G = len(im["pred"]), len(im["gt"])
        rot = np.zeros((P, G))
        tra = np.zeros((P, G))
        iou = np.zeros((P, G))
        for i, p in enumerate(im["pred"]):
            for j, g in enumerate(im["gt"]):
                rot[i, j] = rotation_error_deg(p["R"], g["R"], symmetric_axis)
                tra[i, j] = translation_error(p["t"], g["t"]) / cm
                iou[i, j] = iou_3d(p["R"], p["t"], p["size"], g["R"], g["t"], g["size"])
        per.append((np.array([p["score"] for p in im["pred"]], float), rot, tra, iou))

    def ap(test) -> float:
        scores, tps = [], []
        for s, rot, tra, iou in per:
            ok = test(rot, tra, iou)
            scores.append(s)
            tps.append(greedy_match(s, ok, rot + tra + (1 - iou)))
        return average_precision(np.concatenate(scores) if scores else np.zeros(0),
                                 np.concatenate(tps) if tps else np.zeros(0, bool), n_gt)

    return {"iou": {th: ap(lambda r, t, i, th=th: i >= th) for th in ious},
            "pose": {(d, c): ap(lambda r, t, i, d=d, c=c: (r <= d) & (t <= c))
                     for d in degrees for c in centimetres},
            "deg": {d: ap(lambda r, t, i, d=d: r <= d) for d in degrees},
            "cm": {c: ap(lambda r, t, i, c=c: t <= c) for c in centimetres}}


# ---------------------------------------------------------------- Chamfer
def chamfer_distance(a: np.ndarray, b: np.ndarray) -> float:
    """2-way Chamfer distance: mean squared nearest-neighbour distance a->b plus b->a.

    a (N, 3), b (M, 3). The paper's Table I reports this times 1e3.
    """
    import open3d as o3d

    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    if len(a) == 0 or len(b) == 0:
        raise ValueError("chamfer_distance: empty point cloud")
    pa = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(a))
    pb = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(b))
    dab = np.asarray(pa.compute_point_cloud_distance(pb))
    dba = np.asarray(pb.compute_point_cloud_distance(pa))
    return float(np.mean(dab ** 2) + np.mean(dba ** 2))


def depth_errors(pred: np.ndarray, gt: np.ndarray, mask: np.ndarray) -> tuple[float, float]:
    """Mean |D - D_gt| and mean |D - D_gt| / D_gt over the pixels of mask (H, W) bool
    (not empty); pred, gt (H, W) depth."""
    err = np.abs(pred[mask] - gt[mask])
    return float(err.mean()), float((err / gt[mask]).mean())


def mask_overlap(pred: np.ndarray, gt: np.ndarray) -> tuple[int, int]:
    """(intersection, union) pixel counts of two masks (H, W) bool: IoU = their ratio."""
    return int((pred & gt).sum()), int((pred | gt).sum())
