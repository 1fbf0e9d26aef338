"""Fitting a model's depth scale on instances it never saw, from camera poses alone.

The car models' depth is unbiased on their training instances and a few percent too far
on new ones (docs/RESULTS.md, session 30): the object's predicted distance, and with
it the pose's translation, carry the bias. A photo does not tell a car's size from its
distance, and the network predicts nearly one size for every car (session 33), so the
factor fitted depends on the mean size of the cars it is fitted on: hundreds of them,
not tens, give a steady one (`draco export --depth-calibration-split train`).

Per instance of a split, each view's pose (the model's maps, its card's test-time
settings and RANSAC distance, as `draco pose`) gives the object's centre in the camera,
and geometry.depth_scale.consistent_scale the factor that makes those centres one world
point; the median over instances is the model's depth scale, recorded in its card
(depth_calibration) and applied by the runtime. Images, masks and cameras only: no
ground-truth depth or NOCS is read.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from .dataset import DatasetInfo, load_instance
from .errors import DracoError
from .geometry.depth_scale import SCALE_RANGE, consistent_scale
from .geometry.pose import THRESHOLD, DegenerateError, correspondences, estimate_pose

MIN_VIEWS = 3   # posed views an instance needs to count


class CalibrationError(DracoError):
    """No depth scale could be measured, or the one measured is not a calibration."""


def posed_centres(net, d, views: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """T_world_cam (P, 4, 4) of the views that gave a pose and the object's centre in each
    of those cameras (P, 3), as `draco pose` computes it with net's own settings."""
    maps = net.predict([d.rgb[v].astype(np.float32) / 255 for v in views],
                       [float(d.K[0, 0])] * len(views))
    poses, centres = [], []
    for v, m in zip(views, maps):
        px = m.pose_pixels
        src, dst = correspondences(np.clip(m.nocs, 1e-6, None), px,
                                   np.where(px, m.depth, 0.0), d.K)
        if len(src) < 10:
            continue
        try:
            p = estimate_pose(src, dst, threshold=net.ransac_threshold or THRESHOLD, seed=v)
        except DegenerateError:
            continue
        poses.append(d.T_world_cam[v])
        centres.append(p.t)
    return np.reshape(poses, (-1, 4, 4)), np.reshape(centres, (-1, 3))


def centres_scale(poses: np.ndarray, centres: np.ndarray) -> float | None:
    """consistent_scale of posed views, cameras (P, 4, 4) and centres (P, 3); None when
    fewer than MIN_VIEWS are posed or the cameras cannot fix a scale."""
    if len(poses) < MIN_VIEWS:
        return None
    try:
        return consistent_scale(poses, centres)
    except ValueError:
        return None


def instance_scale(net, d, views: list[int]) -> float | None:
    """centres_scale of one instance's posed views. net: a runtime.Model whose depth is
    read unscaled (depth_scale 1)."""
    return centres_scale(*posed_centres(net, d, views))


def fit_depth_scale(net, info: DatasetInfo, split: str = "val", every: int = 1,
                    progress: Callable[[int, int], None] | None = None) -> dict:
    """The card's depth_calibration section for net (a runtime.Model) from the split's
    instances: {"scale", "fitted_on", "instances", "interquartile", "method"}. Every
    every-th view of each instance is posed. Raises CalibrationError when no instance of
    the split yields a scale, or when their median is outside SCALE_RANGE (the model's
    poses do not agree)."""
    names = info.split(split)
    previous, net.depth_scale = net.depth_scale, 1.0
    scales = []
    try:
        for i, name in enumerate(names):
            d = load_instance(info, name, ground_truth=False)
            k = instance_scale(net, d, list(range(0, len(d.rgb), every)))
            if k is not None and np.isfinite(k) and k > 0:
                scales.append(k)
            if progress:
                progress(i + 1, len(names))
    finally:
        net.depth_scale = previous
    if not scales:
        raise CalibrationError(f"{info.root}: no instance of split {split!r} gave "
                               f"{MIN_VIEWS} posed views for the depth scale")
    q1, k, q3 = np.percentile(scales, [25, 50, 75])
    if not SCALE_RANGE[0] <= k <= SCALE_RANGE[1]:
        raise CalibrationError(f"{info.root}: split {split!r}: the views' poses disagree "
                               f"(median scale {k:.3g}, outside {SCALE_RANGE[0]}-"
                               f"{SCALE_RANGE[1]}): no depth calibration")
    return {"scale": float(k), "fitted_on": f"{info.root}:{split}",
            "every": every, "instances": len(scales), "interquartile": [float(q1), float(q3)],
            "method": "median over instances of the factor that makes each instance's "
                      "posed centres agree in the world frame (camera poses; no depth)"}
