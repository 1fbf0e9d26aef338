"""Training and measuring C3DPO on a dataset's 2D keypoints (`draco train --stage c3dpo`).

Training reads the training split's keypoints, visibility and intrinsics
only. Measurement on another split: the reprojection error, and canonical
consistency against the ground-truth keypoints in NOCS after one similarity
for the whole split (which may be a reflection: C3DPO's frame is arbitrary).
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from .. import files
from ..dataset import load_dataset, load_keypoints
from ..geometry.pose import umeyama
from . import c3dpo


@dataclass
class C3DPOTrainConfig:
    data: str
    out: str
    epochs: int = 60
    batch_size: int = 256
    lr: float = 1e-3               # Adam (paper: SGD 1e-3 with batches of 1024, 90 epochs)
    decay_at: tuple[float, ...] = (0.8,)
    seed: int = 0
    threads: int = 0
    net: dict = field(default_factory=dict)   # C3DPOConfig overrides (width, blocks, ...)


def prepare(info, names: list[str], ground_truth: bool = False):
    ks = load_keypoints(info, names, ground_truth=ground_truth)
    kp, vis, centre, scale = c3dpo.normalise_keypoints(ks.keypoints, ks.K)
    return ks, kp, vis, centre, scale


def fit(cfg: C3DPOTrainConfig, progress=None) -> dict:
    """Train, save OUT/c3dpo.pt and OUT/metrics.json (val split); returns the metrics."""
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    info = load_dataset(cfg.data)
    _, kp, vis, _, _ = prepare(info, info.split("train"))
    model = c3dpo.C3DPO(c3dpo.C3DPOConfig(n_keypoints=kp.shape[1], **cfg.net))
    opt = torch.optim.Adam(model.parameters(), cfg.lr)
    kp_t, vis_t = torch.from_numpy(kp), torch.from_numpy(vis)
    steps_per_epoch = math.ceil(len(kp) / cfg.batch_size)
    total = cfg.epochs * steps_per_epoch
    step, t0, last = 0, time.perf_counter(), {}
    model.train()
    for epoch in range(cfg.epochs):
        perm = torch.randperm(len(kp), generator=gen)
        for b in range(0, len(kp), cfg.batch_size):
            idx = perm[b:b + cfg.batch_size]
            if len(idx) < 2:
                continue                                   # BatchNorm needs two samples
            lr = cfg.lr * 0.1 ** sum(step / total >= f for f in cfg.decay_at)
            for g in opt.param_groups:
                g["lr"] = lr
            loss = c3dpo.losses(model, kp_t[idx], vis_t[idx], gen)
            opt.zero_grad(set_to_none=True)
            loss["total"].backward()
            opt.step()
            step += 1
            last = {k: float(v.detach()) for k, v in loss.items()}
            if progress is not None:
                progress(step, total, last)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    metrics = {"steps": step, "train_seconds": round(time.perf_counter() - t0, 1),
               **{f"train_{k}": v for k, v in last.items()},
               **{f"val_{k}": v for k, v in evaluate(model, info, "val").items()
                  if not isinstance(v, dict)}}
    c3dpo.save(model, out / "c3dpo.pt", {"train": _jsonable(asdict(cfg)), "metrics": metrics,
                                     "keypoint_names": info.keypoint_names})
    files.write_json(out / "config.json", {"train": _jsonable(asdict(cfg)),
                                        "c3dpo": asdict(model.cfg)})
    files.write_json(out / "metrics.json", metrics)
    return metrics


def _jsonable(d: dict) -> dict:
    return json.loads(json.dumps(d, default=list))


def evaluate(model: c3dpo.C3DPO, info, split: str) -> dict:
    """Reprojection error (normalised units and pixels) and canonical consistency.

    Canonical consistency: each view's predicted canonical keypoints X and the
    instance's GT keypoints in NOCS are both centred and scaled to unit RMS
    (C3DPO's scale is per view and arbitrary); one similarity, reflection
    allowed, maps all views' X onto the GT; the error is the mean keypoint
    distance after it, in NOCS units (fractions of the box diagonal).
    """
    ks, kp, vis, _, scale = prepare(info, info.split(split), ground_truth=True)
    pred = c3dpo.predict(model, kp, vis)
    Y, X = pred["Y"], pred["X"]
    v = vis.astype(np.float64)
    proj = Y[..., :2] - (Y[..., :2] * v[..., None]).sum(1, keepdims=True) / np.maximum(
        v.sum(1), 1)[:, None, None]
    err = np.linalg.norm(proj - kp, axis=-1)
    rep = float((err * v).sum() / v.sum())
    px = err * scale[:, None] * ks.K[:, 0, 0, None]
    rep_px = float((px * v).sum() / v.sum())

    gt = ks.keypoints_nocs[ks.instance]                         # (N, K, 3)
    Xn, gt_c, gt_rms = unit_shapes(X), *unit_shapes(gt, return_rms=True)
    s, R, t = umeyama(Xn.reshape(-1, 3), gt_c.reshape(-1, 3), allow_reflection=True)
    aligned = s * Xn @ R.T + t
    kp_err = np.linalg.norm(aligned - gt_c, axis=-1) * gt_rms[:, None]   # NOCS units
    # The same before canonicalization: camera-frame shapes, one alignment.
    Yn = unit_shapes(Y)
    s2, R2, t2 = umeyama(Yn.reshape(-1, 3), gt_c.reshape(-1, 3), allow_reflection=True)
    cam_err = np.linalg.norm(s2 * Yn @ R2.T + t2 - gt_c, axis=-1) * gt_rms[:, None]
    return {"views": len(kp), "reprojection": rep, "reprojection_px": rep_px,
            "canonical_kp_error": float(kp_err.mean()),
            "canonical_kp_error_median": float(np.median(kp_err)),
            "camera_frame_kp_error": float(cam_err.mean()),
            "reflection": bool(np.linalg.det(R) < 0),
            "alignment": {"s": s, "R": R.tolist(), "t": t.tolist()}}


def unit_shapes(P: np.ndarray, return_rms: bool = False):
    """Centre each set (N, K, 3) and scale it to unit RMS radius."""
    c = P - P.mean(1, keepdims=True)
    rms = np.sqrt((c ** 2).sum(-1).mean(1))
    out = c / rms[:, None, None]
    return (out, rms) if return_rms else out


def histogram_figure(model: c3dpo.C3DPO, info, split: str, keypoint: int = 0,
                     bins: int = 64) -> np.ndarray:
    """The canonicalization histogram (paper Fig. 6) as an RGB image (H, W, 3) uint8.

    Left: where one keypoint lies in the (normalised, centred) image over all
    views of the split; right: where C3DPO puts it in the canonical frame
    (x-z plane, unit-RMS shapes). A consistent canonical frame concentrates it.
    """
    import cv2

    from ..viz import label

    _, kp, vis, _, _ = prepare(info, info.split(split))
    X = unit_shapes(c3dpo.predict(model, kp, vis)["X"])
    sel = vis[:, keypoint]
    panels = []
    for pts, title in ((kp[sel, keypoint], "image (before)"),
                       (X[sel, keypoint][:, [0, 2]], "canonical x-z (after)")):
        h, _, _ = np.histogram2d(pts[:, 1], pts[:, 0], bins=bins, range=[[-2.5, 2.5]] * 2)
        h = (255 * np.sqrt(h / max(h.max(), 1))).astype(np.uint8)
        img = cv2.applyColorMap(cv2.resize(h, (256, 256), interpolation=cv2.INTER_NEAREST),
                                cv2.COLORMAP_INFERNO)[..., ::-1]
        panels.append(label(np.ascontiguousarray(img), title))
    name = info.keypoint_names[keypoint]
    body = np.concatenate(panels, 1)
    header = label(np.zeros((16, body.shape[1], 3), np.uint8),
                   f"keypoint '{name}', {int(sel.sum())} views of the {split} split")
    return np.concatenate([header, body], 0)
