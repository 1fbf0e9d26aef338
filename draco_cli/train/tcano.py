"""T_cano for every view of a split: C3DPO on the keypoints, the network's depth,
and the geometry of draco_cli.canon. Feeds stage 2 (N_depth) and its measurement.

C3DPO's orthographic camera cannot tell a shape from its mirror image seen
with depth reversed; a learned frame may be mirrored. Which one the depth
agrees with is decided once per dataset from the training views' alignment
residuals (predicted depth only), and C3DPO's outputs are flipped to match.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from .. import canon
from ..dataset import load_instance, load_keypoints
from ..geometry.pose import DegenerateError
from . import c3dpo
from .c3dpo_fit import unit_shapes

FLIP = np.diag([1.0, 1.0, -1.0])
# view: the paper's per-view T_cano; instance: one rotation per instance, scale and
# translation per view from the keypoints; rigid: everything per instance via the poses.
MODES = ("instance", "view", "rigid")


@dataclass
class CanonResult:
    M: np.ndarray          # (N, 4, 4) cam-to-NOCS per view
    valid: np.ndarray      # (N,) bool: the NOCS terms use this view
    instance: np.ndarray   # (N,) instance index
    view: np.ndarray       # (N,) view index
    stats: dict


def c3dpo_outputs(model: c3dpo.C3DPO, ks, flip: bool = False) -> dict[str, np.ndarray]:
    """X, R, Y for a KeypointSet, mirrored (X -> F X, R -> F R F) when flip."""
    kp, vis, _, _ = c3dpo.normalise_keypoints(ks.keypoints, ks.K)
    out = c3dpo.predict(model, kp, vis)
    if flip:
        out = {"X": out["X"] @ FLIP, "R": FLIP @ out["R"] @ FLIP, "Y": out["Y"] @ FLIP}
    return out


def principal_frame(X: np.ndarray) -> np.ndarray:
    """Rotation E (3, 3) whose columns are the principal axes of the mean canonical shape
    (X (N, K, 3)), largest first. C3DPO's frame is an arbitrary rotation; in E's frame the
    object's box is axis-aligned (for box-like categories), like the NOCS box."""
    mean = X.mean(0)
    w, V = np.linalg.eigh(np.cov((mean - mean.mean(0)).T))
    E = V[:, ::-1]
    if np.linalg.det(E) < 0:
        E[:, 2] = -E[:, 2]
    return E


def alignment_residuals(Y: np.ndarray, P: np.ndarray, ok: np.ndarray) -> float:
    """Relative residual of the keypoint similarity P ~ s A Y + t (inf if it fails)."""
    a = canon.view_alignment(Y, P, ok, max_residual=np.inf)
    return np.inf if a is None else canon.relative_residual(Y[ok], P[ok], a)


@torch.no_grad()
def predict_depth(net, rgb: np.ndarray, device="cpu", batch: int = 32) -> np.ndarray:
    """The network's depth (V, H, W) for uint8 images (V, H, W, 3)."""
    net.eval()
    out = []
    for b in range(0, len(rgb), batch):
        x = torch.from_numpy(rgb[b:b + batch]).permute(0, 3, 1, 2).float().to(device) / 255
        out.append(net(x, with_nocs=False)["depth"][:, 0].cpu().numpy())
    return np.concatenate(out).astype(np.float64)


def compute(info, names: list[str], model: c3dpo.C3DPO, depth_of, mode: str = "instance",
            flip: bool | None = None, max_residual: float = 0.3, progress=None
            ) -> CanonResult:
    """T_cano for all views of the named instances.

    depth_of(instance_data) -> (V, H, W) depth (the network's, in training);
    flip None decides the mirror from these views' residuals.
    """
    if mode not in MODES:
        raise ValueError(f"mode: expected one of {', '.join(MODES)}, got {mode!r}")
    ks = load_keypoints(info, names)
    outs = {f: c3dpo_outputs(model, ks, f) for f in (False, True)}
    Ms, valid, res_stats = [], [], {"views": 0, "aligned": 0, "flip_votes": 0}
    per_instance = []
    for i, name in enumerate(names):
        d = load_instance(info, name, ground_truth=False)
        depth = depth_of(d).astype(np.float32)
        d.rgb = None                                        # only geometry is kept
        sel = np.flatnonzero(ks.instance == i)
        pts = [canon.keypoint_points(d.keypoints[v], depth[v], d.K, d.mask[v])
               for v in range(len(sel))]
        votes = [alignment_residuals(outs[True]["Y"][j], *pts[v]) <
                 alignment_residuals(outs[False]["Y"][j], *pts[v]) for v, j in enumerate(sel)]
        res_stats["flip_votes"] += int(sum(votes))
        per_instance.append((d, depth, sel, pts))
        if progress is not None:
            progress(i + 1, 2 * len(names))
    if flip is None:
        flip = res_stats["flip_votes"] > len(ks.instance) / 2
    out = outs[flip]
    E = principal_frame(out["X"])
    out = {"X": out["X"] @ E, "R": out["R"] @ E, "Y": out["Y"]}
    for i, (d, depth, sel, pts) in enumerate(per_instance):
        aligns = [canon.view_alignment(out["Y"][j], *pts[v], max_residual)
                  for v, j in enumerate(sel)]
        ok = np.array([a is not None for a in aligns])
        res_stats["views"] += len(sel)
        res_stats["aligned"] += int(ok.sum())
        if mode == "view":
            M = np.array([canon.view_t_cano(out["X"][j], out["R"][j], a) if a is not None
                          else np.full((4, 4), np.nan) for j, a in zip(sel, aligns)])
            v_ok = ok
        else:
            Rc = np.array([out["R"][j].T @ a[1].T if a is not None else np.eye(3)
                           for j, a in zip(sel, aligns)])
            kps = None
            if mode == "instance":
                shape = unit_shapes(out["X"][sel]).mean(0)
                kps = (np.array([p[0] for p in pts]), np.array([p[1] for p in pts]))
            try:
                M, v_ok, _ = canon.instance_t_cano(Rc, ok, d.T_world_cam, depth, d.mask, d.K,
                                                   kps, shape if kps else None)
            except DegenerateError:
                M, v_ok = np.full((len(sel), 4, 4), np.nan), np.zeros(len(sel), bool)
        Ms.append(M)
        valid.append(v_ok)
        if progress is not None:
            progress(len(names) + i + 1, 2 * len(names))
    res_stats.update(flip=bool(flip), mode=mode, skipped=int(len(ks.instance) -
                                                             np.concatenate(valid).sum()))
    return CanonResult(np.concatenate(Ms), np.concatenate(valid), ks.instance, ks.view,
                       res_stats)
