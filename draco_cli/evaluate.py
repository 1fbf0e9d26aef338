"""`draco evaluate`: the paper's measurements of an exported model, through the runtime.

Everything here reads ground truth (depth, NOCS, poses, boxes): it is the
measurement side, never training. Definitions: draco_cli.report.DEFINITIONS (written into every report).
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Callable

import cv2
import numpy as np

from .bootstrap import RESAMPLES, bootstrap_interval, resample_groups
from .geometry.camera import backproject
from .conventions import ALPHA, SSIM_C1, SSIM_C2, valid_nocs
from .metrics import (average_precision, chamfer_distance, iou_3d, pose_map, rotation_error_deg,
                      translation_error)
from .geometry.pose import THRESHOLD, DegenerateError, correspondences, estimate_pose
from .geometry.similarity import Similarity, fit_similarity, sample_pairs  # noqa: F401 (E.fit_similarity)

DEG_CURVE = np.arange(0, 61, 1.0)
CM_CURVE = np.arange(0, 31, 1.0)
TABLE_POSE = ((5, 5), (10, 5), (10, 10), (30, 15))
# Maps kept between the two passes when the frame is fitted on the measured split
# (about 25 val instances of 13 views at 192 px: 250 MB).
CACHE_BYTES = 2 << 30


# ---------------------------------------------------------------- photometric error
def _ssim(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Per-pixel SSIM (H, W, C) on 3x3 windows, reflected borders (train.losses.ssim)."""
    c1, c2 = SSIM_C1, SSIM_C2
    blur = lambda a: cv2.blur(a, (3, 3), borderType=cv2.BORDER_REFLECT_101)  # noqa: E731
    mx, my = blur(x), blur(y)
    sx, sy, sxy = blur(x * x) - mx * mx, blur(y * y) - my * my, blur(x * y) - mx * my
    return ((2 * mx * my + c1) * (2 * sxy + c2)) / ((mx * mx + my * my + c1) * (sx + sy + c2))


def warp_into(source: np.ndarray, depth: np.ndarray, K: np.ndarray, T_src_tgt: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """The source image (H, W, C) seen from the target through its depth (H, W):
    returns the warped image and where it is valid (H, W)."""
    h, w = depth.shape
    X = backproject(depth, K).reshape(-1, 3) @ T_src_tgt[:3, :3].T + T_src_tgt[:3, 3]
    z = X[:, 2]
    u = K[0, 0] * X[:, 0] / np.maximum(z, 1e-6) + K[0, 2]
    v = K[1, 1] * X[:, 1] / np.maximum(z, 1e-6) + K[1, 2]
    ok = (z > 1e-3) & (u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1)
    out = cv2.remap(source.astype(np.float32), u.reshape(h, w).astype(np.float32),
                    v.reshape(h, w).astype(np.float32), cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_CONSTANT)
    return out.reshape(h, w, -1), ok.reshape(h, w)


def photometric_map(pred: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Per-pixel L_ph (H, W) of images (H, W, C) in [0, 1]: ALPHA (1 - SSIM) / 2 +
    (1 - ALPHA) |pred - target|, channels averaged (train.losses.photometric_map in numpy)."""
    dssim = np.clip((1 - _ssim(pred, target)) / 2, 0, 1).mean(-1)
    l1 = np.abs(pred - target).mean(-1)
    return ALPHA * dssim + (1 - ALPHA) * l1


def photometric_error(target: np.ndarray, sources: list[np.ndarray], depth: np.ndarray,
                      K: np.ndarray, T_tgt: np.ndarray, T_srcs: list[np.ndarray],
                      mask: np.ndarray) -> float:
    """L_ph of the neighbours warped into the target (images float (H, W, 3) in [0, 1])."""
    errs = []
    for src, T_src in zip(sources, T_srcs):
        warped, ok = warp_into(src, depth, K, np.linalg.inv(T_src) @ T_tgt)
        m = mask & ok
        if not m.any():
            continue
        errs.append(float(photometric_map(warped, target)[m].mean()))
    return float(np.mean(errs)) if errs else float("nan")


# ---------------------------------------------------------------- accumulation
@dataclass
class Row:
    """Per-view numbers of one method (the model, or the Oracle)."""

    chamfer_inst: list = field(default_factory=list)
    l1_inst: list = field(default_factory=list)
    chamfer_canon: list = field(default_factory=list)
    l1_canon: list = field(default_factory=list)
    poses: list = field(default_factory=list)
    rot_err: list = field(default_factory=list)
    tra_err: list = field(default_factory=list)
    multiview: list = field(default_factory=list)
    depth_l1: list = field(default_factory=list)
    depth_absrel: list = field(default_factory=list)
    photometric: list = field(default_factory=list)
    mask_iou: list = field(default_factory=list)
    ends: list = field(default_factory=list)    # per instance: each list's length at its end

    def end_instance(self) -> None:
        """Close the current instance: what was appended since the last call is its."""
        self.ends.append({f.name: len(getattr(self, f.name)) for f in fields(self)
                          if f.name != "ends"})

    def groups(self, name: str) -> np.ndarray:
        """The instance index (N,) of each of the N items of list `name`; items after the
        last end_instance() form one more instance."""
        ends = np.array([e[name] for e in self.ends], int)
        return np.searchsorted(ends, np.arange(len(getattr(self, name))), side="right")

    @property
    def instances(self) -> int:
        """Instances closed, plus one if items were appended after the last close."""
        last = self.ends[-1] if self.ends else {}
        return len(self.ends) + any(len(getattr(self, f.name)) > last.get(f.name, 0)
                                    for f in fields(self) if f.name != "ends")


def nocs_scores(row: Row, F: Similarity, nocs, mask, gt_nocs, gt_mask, rng,
                allow_reflection: bool) -> bool:
    """Chamfer and L1 after instance-wise alignment and after F; False (nothing scored)
    where the prediction or the ground truth has under 10 points."""
    gt_pts = gt_nocs[gt_mask & valid_nocs(gt_nocs)]
    pts = nocs[mask].astype(np.float64)
    if len(pts) < 10 or len(gt_pts) < 10:
        return False
    both = mask & gt_mask & valid_nocs(gt_nocs)
    a, b = sample_pairs(nocs, mask, gt_nocs, gt_mask, 4096, rng)
    try:
        inst = fit_similarity(a, b, allow_reflection)
    except DegenerateError:
        inst = F
    for fn, ch, l1 in ((inst, row.chamfer_inst, row.l1_inst), (F, row.chamfer_canon,
                                                                row.l1_canon)):
        ch.append(1e3 * chamfer_distance(fn(pts), gt_pts))
        if both.any():                  # L1 needs pixels both masks hold (JSON has no NaN)
            l1.append(1e3 * float(np.abs(fn(nocs[both].astype(np.float64))
                                         - gt_nocs[both]).mean()))
    return True


def pose_scores(row: Row, nocs_doc, mask, depth, K, T_world_cam, box_extent, seed: int,
                threshold: float = THRESHOLD) -> None:
    """Pose of one view from documented-frame NOCS and depth, against the GT pose;
    threshold: RANSAC inlier distance (fraction of the object size)."""
    gt = gt_pose(T_world_cam, box_extent)
    pred = []
    src, dst = correspondences(np.clip(nocs_doc, 1e-6, None), mask, depth, K)
    if len(src) >= 10:
        try:
            p = estimate_pose(src, dst, threshold=threshold, seed=seed)
            pred = [{"R": p.R, "t": p.t, "size": p.size, "score": p.inlier_ratio}]
            row.rot_err.append(rotation_error_deg(p.R, gt["R"]))
            row.tra_err.append(float(np.linalg.norm(p.t - gt["t"])) * 100)
        except DegenerateError:
            pass
    if not pred:
        missed_pose(row, gt)
    else:
        row.poses.append({"pred": pred, "gt": [gt]})


def gt_pose(T_world_cam: np.ndarray, box_extent) -> dict:
    """The object's pose in the camera (R, t) and its box size from the camera pose (4, 4)."""
    T = np.linalg.inv(T_world_cam)
    return {"R": T[:3, :3], "t": T[:3, 3], "size": np.asarray(box_extent, float)}


def missed_pose(row: Row, gt: dict) -> None:
    """A view without a pose: a ground truth no prediction matches (a miss in every AP)."""
    row.rot_err.append(np.inf)
    row.tra_err.append(np.inf)
    row.poses.append({"pred": [], "gt": [gt]})


def summarise(row: Row) -> dict:
    """Means and mAPs of a Row (AP in %)."""
    m = pose_map(row.poses, degrees=(5, 10, 15, 30), centimetres=(5, 10, 15),
                 ious=(0.25, 0.5)) if row.poses else None
    mean = lambda v: float(np.mean(v)) if len(v) else None  # noqa: E731  (JSON has no NaN)
    out = {"views": len(row.chamfer_canon), "instances": row.instances,
           "chamfer_recon": mean(row.chamfer_inst), "l1_recon": mean(row.l1_inst),
           "chamfer_recon_canon": mean(row.chamfer_canon), "l1_recon_canon": mean(row.l1_canon),
           "multiview_chamfer": mean(row.multiview),
           "depth_l1": mean(row.depth_l1), "depth_absrel": mean(row.depth_absrel),
           "photometric": mean(row.photometric), "mask_iou": mean(row.mask_iou)}
    if m is not None:
        out["pose_map"] = {f"{d}deg_{c}cm": 100 * m["pose"][(d, c)] for d, c in TABLE_POSE}
        out["iou_map"] = {f"iou{int(100 * k)}": 100 * v for k, v in m["iou"].items()}
        out["rotation_error_median_deg"] = float(np.median(row.rot_err))
        out["translation_error_median_cm"] = float(np.median(row.tra_err))
    return out


# ---------------------------------------------------------------- intervals
MEANS = {"chamfer_recon": "chamfer_inst", "l1_recon": "l1_inst",
         "chamfer_recon_canon": "chamfer_canon", "l1_recon_canon": "l1_canon",
         "multiview_chamfer": "multiview", "depth_l1": "depth_l1",
         "depth_absrel": "depth_absrel", "photometric": "photometric", "mask_iou": "mask_iou"}


def pose_table(poses: list[dict], cm: float = 0.01) -> dict[str, np.ndarray]:
    """Per view (N,): score (NaN without a prediction), rotation error (deg), translation
    error (cm) and box IoU of its prediction, for views of one object and at most one
    prediction each (evaluate's), where greedy matching is the threshold test itself."""
    n = len(poses)
    t = {"score": np.full(n, np.nan), "rot": np.full(n, np.inf), "tra": np.full(n, np.inf),
         "iou": np.zeros(n)}
    for i, im in enumerate(poses):
        if im["pred"]:
            p, g = im["pred"][0], im["gt"][0]
            t["score"][i] = p["score"]
            t["rot"][i] = rotation_error_deg(p["R"], g["R"])
            t["tra"][i] = translation_error(p["t"], g["t"]) / cm
            t["iou"][i] = iou_3d(p["R"], p["t"], p["size"], g["R"], g["t"], g["size"])
    return t


def _ap(table: dict, ok: np.ndarray) -> Callable[[np.ndarray], float]:
    """AP (%) over the views idx (M,), ok (N,) the views whose prediction passes."""
    def statistic(idx: np.ndarray) -> float:
        has = ~np.isnan(table["score"][idx])
        return 100 * average_precision(table["score"][idx][has], ok[idx][has], len(idx))
    return statistic


def figures(row: Row) -> dict[str, tuple[str, Callable[[np.ndarray], float]]]:
    """Every figure of summarise(row) (dotted keys for nested ones) as (the Row list whose
    items it is computed from, the figure from item indices (M,)); summarise's value is
    the figure of all items."""
    out = {}
    for key, name in MEANS.items():
        values = np.asarray(getattr(row, name), float)
        out[key] = (name, lambda idx, v=values: float(np.mean(v[idx])))
    if row.poses:
        t = pose_table(row.poses)
        for d, c in TABLE_POSE:
            out[f"pose_map.{d}deg_{c}cm"] = ("poses", _ap(t, (t["rot"] <= d) & (t["tra"] <= c)))
        for k in (0.25, 0.5):
            out[f"iou_map.iou{int(100 * k)}"] = ("poses", _ap(t, t["iou"] >= k))
        for key, name in (("rotation_error_median_deg", "rot_err"),
                          ("translation_error_median_cm", "tra_err")):
            values = np.asarray(getattr(row, name), float)
            out[key] = (name, lambda idx, v=values: float(np.median(v[idx])))
    return out


def intervals(row: Row, resamples: int = RESAMPLES, seed: int = 0) -> dict:
    """95 % bootstrap interval [lo, hi] of every figure of summarise(row) over its
    instances (resamples draws, seeded: rows with as many instances get the same draws),
    nested like summarise's dict; None where a figure has no items."""
    draws = resample_groups(row.instances, resamples, seed)
    out: dict = {}
    for key, (name, statistic) in figures(row).items():
        ci = bootstrap_interval(statistic, row.groups(name), draws) if getattr(row, name) \
            else None
        *outer, last = key.split(".")
        node = out
        for k in outer:
            node = node.setdefault(k, {})
        node[last] = list(ci) if ci is not None else None
    return out


def ap_curves(row: Row) -> tuple[np.ndarray, np.ndarray]:
    """Fraction of views (%) under each rotation threshold (deg) and translation threshold
    (cm): with one object and one prediction per image, the AP at a threshold is this
    fraction weighted by score order; we plot the mAP of pose_map at each threshold."""
    deg = pose_map(row.poses, degrees=tuple(DEG_CURVE), centimetres=(1e9,), ious=())["deg"]
    cm = pose_map(row.poses, degrees=(1e9,), centimetres=tuple(CM_CURVE), ious=())["cm"]
    return (np.array([100 * deg[d] for d in DEG_CURVE]),
            np.array([100 * cm[c] for c in CM_CURVE]))


def prune(points: np.ndarray, n: int, rng) -> np.ndarray:
    return points[rng.choice(len(points), n, replace=False)] if len(points) > n else points


# ---------------------------------------------------------------- the whole measurement
class NoFrameViews(RuntimeError):
    """No view of the alignment split has a map to fit a row's frame transform on."""


@dataclass
class Report:
    """What run() measured: per row its Row and summary, the frame transforms F, the
    RANSAC inlier distances, one example view, and how it was measured."""

    model: str
    sha256: str | None
    data: str
    split: str
    align_split: str
    every: int
    frames: dict
    thresholds: dict
    protocol: dict
    rows: dict
    summary: dict
    example: tuple | None = None

    def metrics(self) -> dict:
        """metrics.json of the report (draco_cli.report)."""
        return {"model": self.model, "sha256": self.sha256, "data": self.data,
                "split": self.split, "align_split": self.align_split, "every": self.every,
                "frame_transform": {k: f.to_json() for k, f in self.frames.items()},
                "ransac_threshold": self.thresholds, **self.protocol, "summary": self.summary}


def _load_views(nets: dict, info, name: str, every: int, maps: dict | None = None):
    """(instance, its measured views, {row: that row's model's Maps of them}); maps:
    the rows' Maps of this instance already predicted, else they are predicted."""
    from .dataset import DatasetError, load_instance

    d = load_instance(info, name)
    if d.depth is None:
        raise DatasetError(f"{info.root / name}: no ground-truth depth/NOCS to measure")
    views = list(range(0, len(d.rgb), every))
    if maps is None:
        images = [d.rgb[v].astype(np.float32) / 255 for v in views]
        maps = {k: n.predict(images, [float(d.K[0, 0])] * len(views)) for k, n in nets.items()}
    return d, views, maps


def _fit_frames(instances, nets, canon: dict, rngs: dict, align_split: str) -> dict:
    """{row: the frame transform} fitted on the alignment split's views; nets: the rows
    of networks (their maps come with the instances), canon: the other rows' maps,
    rngs: {row: its generator}."""
    from .geometry.similarity import FrameFit

    frames = {k: FrameFit(rngs[k]) for k in (*nets, *canon)}
    for d, views, maps in instances:
        for j, v in enumerate(views):
            for key, ms in maps.items():
                # The frame is fitted where pose is estimated (Maps.pose_pixels).
                frames[key].add(ms[j].nocs, ms[j].pose_pixels, d.nocs[v], d.mask[v])
            for key, cmaps in canon.items():
                if (d.name, v) in cmaps:
                    frames[key].add(cmaps[d.name, v][0], d.mask[v], d.nocs[v], d.mask[v])
    for k, frame in frames.items():
        if not len(frame):
            raise NoFrameViews(f"{k} row: no view of the {align_split} split has a map to fit "
                               "the frame transform on")
    return {k: frame.fit() for k, frame in frames.items()}


def _image_scores(row: Row, d, v: int, m) -> None:
    """Mask IoU, depth errors and photometric error of the model's maps of one view."""
    from .metrics import depth_errors, mask_overlap

    gt_m = d.mask[v]
    inter, union = mask_overlap(m.foreground, gt_m)
    row.mask_iou.append(inter / max(union, 1))
    if gt_m.any():
        l1, absrel = depth_errors(m.depth, d.depth[v], gt_m)
        row.depth_l1.append(l1)
        row.depth_absrel.append(absrel)
    nb = [u for u in (v - 1, v + 1) if 0 <= u < len(d.rgb)]
    row.photometric.append(photometric_error(
        d.rgb[v] / 255.0, [d.rgb[u] / 255.0 for u in nb], m.depth, d.K,
        d.T_world_cam[v], [d.T_world_cam[u] for u in nb], gt_m))


def _measure_instance(rows: dict, F: dict, canon: dict, d, views, maps, rngs: dict, seed: int,
                      thresholds: dict):
    """Every row's scores on one instance of the measured split; its first view's maps.
    rngs: {row: its generator, "gt": the ground truth's}."""
    fused = {k: [] for k in F}
    gt_union = []
    extent = d.bbox_extent if d.bbox_extent is not None else _extent(d)
    for j, v in enumerate(views):
        gt_m = d.mask[v]
        cands = {}
        for key, ms in maps.items():        # the rows of networks: their own maps
            m = ms[j]
            _image_scores(rows[key], d, v, m)
            cands[key] = (m.nocs, m.foreground, m.depth, m.pose_pixels)
        gt_union.append(d.nocs[v][gt_m & valid_nocs(d.nocs[v])])
        for key, cmaps in canon.items():
            if (d.name, v) in cmaps:
                cands[key] = (cmaps[d.name, v][0], gt_m, cmaps[d.name, v][1], gt_m)
        for key in F:
            if key not in cands:
                # Every row on the same views: no map is a failed pose, not a skip.
                missed_pose(rows[key], gt_pose(d.T_world_cam[v], extent))
                continue
            nocs, msk, dep, pose_msk = cands[key]
            reflect = bool(np.linalg.det(F[key].R) < 0)
            doc = F[key](nocs.reshape(-1, 3).astype(np.float64)).reshape(nocs.shape)
            if nocs_scores(rows[key], F[key], nocs, msk, d.nocs[v], gt_m, rngs[key], reflect):
                fused[key].append(doc[msk])
            # Pose has its own pixels (Maps.pose_pixels) and its own gate (pose_scores).
            pose_scores(rows[key], doc, pose_msk, dep, d.K, d.T_world_cam[v], extent, seed + v,
                        thresholds[key])
    gt_all = prune(np.concatenate(gt_union), 8000, rngs["gt"])
    for key, parts in fused.items():
        if parts:
            rows[key].multiview.append(1e3 * chamfer_distance(
                prune(np.concatenate(parts), 8000, rngs[key]), gt_all))
    for r in rows.values():
        r.end_instance()
    return (d.rgb[views[0]], maps["model"][0]) if views else None


def run(net, info, split: str = "test", align_split: str = "val", *, every: int = 1,
        c3dpo=None, baseline_kps: bool = False, depth_net=None, supervised=None,
        resamples: int = 1000, threshold: float | None = None, seed: int = 0,
        progress: Callable[[int, int], None] | None = None) -> Report:
    """The paper's measurements of a model (runtime.Model) on a dataset (DatasetInfo).

    The frame transform of every row is fitted on align_split, then split is
    measured (the definitions: draco_cli.report.DEFINITIONS). c3dpo: a loaded
    C3DPO model, adding the Oracle row, and with baseline_kps the Baseline-kps
    row from depth_net's depth (default: net); supervised: a model of `draco train
    --stage supervised`, measured as the model is (the fully supervised row). Raises
    DatasetError for a split
    or instance that cannot be measured, NoFrameViews when a row has nothing to
    fit its frame on.
    """
    from .bootstrap import LEVEL
    from .dataset import DatasetError

    names = {s: info.split(s) for s in (align_split, split)}
    for s, n in names.items():
        if not n:
            raise DatasetError(f"{info.root / 'dataset.json'}: split {s!r} is empty or missing")
    depth_net = depth_net or net
    # Rows beside the model's: {row: {(instance, view): (NOCS (H, W, 3), depth (H, W))}}.
    canon = {}
    if c3dpo is not None:
        from .dataset import load_instance

        canon["oracle"] = _canon_maps(info, names, c3dpo, every,
                                      lambda d: load_instance(info, d.name).depth)
        if baseline_kps:
            canon["baseline_kps"] = _canon_maps(info, names, c3dpo, every,
                                                lambda d: _predicted_depth(depth_net, d))
    model_threshold = threshold or net.ransac_threshold or THRESHOLD
    # Baseline-kps poses come from predicted depth too: the model's inlier distance.
    thresholds = {"model": model_threshold, "oracle": THRESHOLD, "baseline_kps": model_threshold}
    nets = {"model": net}
    if supervised is not None:          # its own inlier distance, chosen on val as the model's
        nets["supervised"] = supervised
        thresholds["supervised"] = supervised.ransac_threshold or model_threshold
    # A generator per row, all seeded alike: a row's figures do not depend on which
    # other rows are measured beside it.
    rngs = {k: np.random.default_rng(seed) for k in (*nets, *canon)}
    rngs["gt"] = np.random.default_rng([seed, 1])
    # Both passes count, also when they read the same split (names then has one key).
    total, done = len(names[align_split]) + len(names[split]), [0]

    # Fitting the frame on the measured split itself: its maps are kept for the second
    # pass, up to CACHE_BYTES (the instances are read again, a fraction of predicting).
    cache, kept = {}, [0]

    def instances(s, keep: bool = False):
        for name in names[s]:
            d, views, maps = _load_views(nets, info, name, every, cache.pop(name, None))
            if keep and kept[0] < CACHE_BYTES:
                cache[name] = maps
                kept[0] += sum(m.nbytes for ms in maps.values() for m in ms)
            yield d, views, maps
            done[0] += 1
            if progress is not None:
                progress(done[0], total)

    F = _fit_frames(instances(align_split, keep=align_split == split), nets, canon, rngs,
                    align_split)
    rows = {k: Row() for k in F}
    example = None
    for d, views, maps in instances(split):
        first = _measure_instance(rows, F, canon, d, views, maps, rngs, seed, thresholds)
        if example is None and first is not None:
            example = (*first, d.nocs[views[0]], F["model"])
    summary = {k: summarise(r) for k, r in rows.items()}
    if resamples:
        for k, r in rows.items():
            summary[k]["ci95"] = intervals(r, resamples, seed)
    protocol = {"dataset_seed": (info.meta.get("generator") or {}).get("seed"),
                "bootstrap": {"unit": "instance", "resamples": resamples, "level": LEVEL,
                              "seed": seed},
                "baseline_depth": depth_net.path.name if "baseline_kps" in rows else None,
                "supervised": supervised.path.name if supervised is not None else None,
                "mirror_average": {"model": bool(getattr(net, "flip", False)),
                                   "supervised": bool(getattr(supervised, "flip", False))},
                "refine": {"model": bool(getattr(net, "refine", False)),
                           "supervised": bool(getattr(supervised, "refine", False))},
                "depth_scale": float(getattr(net, "depth_scale", 1.0))}
    return Report(net.path.name, net.card.get("sha256"), str(info.root), split, align_split,
                  every, F, {k: thresholds[k] for k in rows}, protocol, rows, summary, example)


def _extent(d) -> list[float]:
    """The instance's box extent from its GT NOCS (when instance.json has none)."""
    pts = d.nocs[d.mask & valid_nocs(d.nocs)]
    return (2 * np.abs(pts - 0.5).max(0) * d.diagonal).tolist()


def _canon_maps(info, names, c3dpo_model, every: int, depth_of) -> dict:
    """N_depth as the stage-2 target builds it (train.tcano.compute: C3DPO on the 2D
    keypoints, T_cano with depth_of(instance) (V, H, W), then canon.n_depth inside the
    instance's mask) for the views evaluate measures (every k-th) of both splits:
    {(instance, view): (NOCS (H, W, 3) float32, the depth it came from (H, W))}."""
    from . import canon
    from .dataset import load_instance
    from .train.tcano import compute

    depths = {}

    def remembered(d):                  # compute() sees each instance once; n_depth again,
        depth = np.asarray(depth_of(d), np.float32)   # on the measured views only
        depths[d.name] = {v: depth[v] for v in range(0, len(depth), every)}
        return depth

    # One call for both splits: C3DPO's mirror and the principal frame of its mean shape are
    # decided over the views given, so two calls can give two canonical frames (measured: the
    # airplane's eval split came out turned by 180 deg against its align split's frame).
    ns = list(dict.fromkeys(n for split in names.values() for n in split))
    res = compute(info, ns, c3dpo_model, remembered)
    maps = {}
    for i, name in enumerate(ns):
        d = load_instance(info, name, ground_truth=False)
        for j in np.flatnonzero((res.instance == i) & res.valid & (res.view % every == 0)):
            v = int(res.view[j])
            dep = depths[name][v]
            maps[name, v] = (canon.n_depth(res.M[j], dep, d.mask[v], d.K).astype(np.float32),
                             dep)
    return maps


def _predicted_depth(net, d) -> np.ndarray:
    """The model's depth (V, H, W) for every view of an instance (its photos, its camera)."""
    maps = net.predict([im.astype(np.float32) / 255 for im in d.rgb],
                       [float(d.K[0, 0])] * len(d.rgb))
    return np.stack([m.depth for m in maps])
