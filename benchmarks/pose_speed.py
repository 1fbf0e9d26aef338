"""Pose estimation accuracy and speed: RANSAC before and after issue 13, side by side.

    python benchmarks/pose_speed.py [--scenes 150] [--legacy-scenes 15] [--no-photos]

1. The issue-13 grid: 5,000 correspondences, Gaussian noise of 0.02 of the
   object size per axis, 0-70 % outliers (uniform in the object's box), the
   default inlier distance (0.03). Rows: ``old`` (estimate_pose(lo=False), the
   method before issue 13), ``new`` (LO-RANSAC with the adaptive distance,
   adapt=ADAPTIVE; the library default keeps the distance fixed) and ``oracle``
   (plain Umeyama on the true inliers). Medians over scenes of the rotation
   error (deg), translation and scale error (% of the size), the fraction of
   true inliers the result keeps, and the time per call of ransac_similarity
   (estimate_pose adds only the box size); ``fail`` counts
   trials with a rotation error over 5 deg or an exception.
2. Seed spread with structured outliers: 50 % inliers, 25 % that follow the
   object turned 180 deg about its up axis (a front/back confusion), 25 %
   uniform; for each scene the largest angle between the rotation of seed 0
   and those of seeds 1-9.
3. Seed spread on the example photos through the shipped models
   (draco_cli/examples/*.png, intrinsics preset draco-synth-128, the card's
   inlier distance, as `draco pose` does): seeds 0-9.
4. The earlier table (16,384 points, noise 0.002, 30 % outliers) against a
   reference-style loop of 100 hypotheses scored by their summed residual (the
   NOCS reference code: sampling with replacement, no early stop).
"""
from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from draco_cli.metrics import rotation_error_deg
from draco_cli.geometry.pose import ADAPTIVE, DegenerateError, estimate_pose, ransac_similarity, umeyama
import guard

OUTLIERS = (0.0, 0.1, 0.3, 0.5, 0.6, 0.7)
FAIL_DEG = 5.0


def scene(rng: np.random.Generator, n: int = 16384, outliers: float = 0.3,
          noise: float = 0.002):
    """NOCS (n, 3), camera points (n, 3), R, s, t and the true-inlier mask (n,)."""
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    R = q * np.sign(np.linalg.det(q))
    s, t = rng.uniform(0.5, 2.0), rng.uniform(-1, 1, 3) + [0, 0, 3]
    nocs = 0.5 + rng.uniform(-0.5, 0.5, (n, 3)) * [0.4, 0.3, 0.9]
    cam = s * (nocs - 0.5) @ R.T + t + rng.normal(0, noise * s, (n, 3))
    k = int(outliers * n)
    idx = rng.choice(n, k, replace=False)
    cam[idx] = rng.uniform(cam.min(0), cam.max(0), (k, 3))
    inl = np.ones(n, bool)
    inl[idx] = False
    return nocs, cam, R, s, t, inl


def loop_ransac(nocs, cam, rng, iterations: int = 100):
    """Reference-style RANSAC: 100 hypotheses, each scored by its total residual."""
    src = nocs - 0.5
    best, best_model = np.inf, None
    for _ in range(iterations):
        idx = rng.integers(0, len(src), 3)        # with replacement, as the reference
        try:
            s, R, t = umeyama(src[idx], cam[idx])
        except (ValueError, DegenerateError):
            continue
        resid = np.linalg.norm(s * src @ R.T + t - cam, axis=1).sum()
        if resid < best:
            best, best_model = resid, (s, R, t)
    return best_model


def grid(scenes: int) -> None:
    print(f"1. 5,000 points, noise 0.02 of the size, inlier distance 0.03, {scenes} scenes "
          "per row; medians (fail: rotation error > 5 deg or an exception)")
    print(f"{'outliers':>8s} {'method':7s} {'rot deg':>8s} {'trans %':>8s} {'scale %':>8s} "
          f"{'inliers kept':>12s} {'ms/call':>8s} {'fail':>5s}")
    total = {"old": 0, "new": 0}
    for frac in OUTLIERS:
        rows = {"old": [], "new": [], "oracle": []}
        fails = {"old": 0, "new": 0, "oracle": 0}
        for r in range(scenes):
            rng = np.random.default_rng(1000 * int(frac * 100) + r)
            nocs, cam, R, s, t, true = scene(rng, 5000, frac, 0.02)
            for name in rows:
                t0 = time.perf_counter()
                try:
                    if name == "oracle":
                        s2, R2, t2 = umeyama(nocs[true] - 0.5, cam[true])
                        kept = 1.0
                    else:
                        res = ransac_similarity(nocs - 0.5, cam, seed=r, lo=name == "new",
                                                  adapt=ADAPTIVE)
                        s2, R2, t2 = res.s, res.R, res.t
                        kept = float((res.inliers & true).sum() / true.sum())
                except DegenerateError:
                    fails[name] += 1
                    continue
                dt = time.perf_counter() - t0
                err = rotation_error_deg(R2, R)
                fails[name] += err > FAIL_DEG
                rows[name].append((err, np.linalg.norm(t2 - t) / s, abs(s2 - s) / s, kept, dt))
        for name, vals in rows.items():
            med = [statistics.median(v[i] for v in vals) for i in range(5)]
            print(f"{frac * 100:7.0f}% {name:7s} {med[0]:8.3f} {med[1] * 100:8.3f} "
                  f"{med[2] * 100:8.3f} {med[3]:12.3f} {med[4] * 1000:8.1f} {fails[name]:5d}")
            if name in total:
                total[name] += fails[name]
    print(f"failures over {scenes * len(OUTLIERS)} trials: old {total['old']}, "
          f"new {total['new']}")


def flip_scene(rng: np.random.Generator, n: int = 5000, noise: float = 0.02):
    """50 % inliers, 25 % following the object turned 180 deg about its y axis, 25 %
    uniform outliers."""
    nocs, cam, R, s, t, _ = scene(rng, n, 0.0, noise)
    k = n // 4
    idx = rng.permutation(n)
    flip = np.diag([-1.0, 1.0, -1.0])
    a = idx[:k]
    cam[a] = s * (nocs[a] - 0.5) @ (R @ flip).T + t + rng.normal(0, noise * s, (k, 3))
    b = idx[k:2 * k]
    cam[b] = rng.uniform(cam.min(0), cam.max(0), (k, 3))
    return nocs, cam, R


def spread(nocs, cam, threshold: float, lo: bool, adapt=ADAPTIVE) -> float:
    """Largest angle (deg) between the rotation of seed 0 and those of seeds 1-9."""
    Rs = [estimate_pose(nocs, cam, threshold=threshold, seed=sd, lo=lo, adapt=adapt).R
          for sd in range(10)]
    return max(rotation_error_deg(R, Rs[0]) for R in Rs[1:])


def stability(scenes: int) -> None:
    print(f"\n2. seed spread (seeds 0-9, max angle to seed 0), structured outliers, "
          f"5,000 points, noise 0.02, {scenes} scenes")
    for lo in (False, True):
        sp, err = [], []
        for r in range(scenes):
            nocs, cam, R = flip_scene(np.random.default_rng(500 + r))
            sp.append(spread(nocs, cam, 0.03, lo))
            err.append(rotation_error_deg(estimate_pose(nocs, cam, seed=0, lo=lo,
                                                        adapt=ADAPTIVE).R, R))
        print(f"{'new' if lo else 'old':4s} spread median {np.median(sp):6.2f} max {max(sp):6.2f} "
              f"deg; rotation error (seed 0) median {np.median(err):.3f} max {max(err):.2f} deg")


def photos() -> None:
    from draco_cli.geometry.intrinsics import load_intrinsics
    from draco_cli.geometry.pose import THRESHOLD, correspondences
    from draco_cli.files import read_photo
    from draco_cli.runtime import Model

    print("\n3. seed spread on the example photos (draco pose: preset draco-synth-128, "
          "the card's inlier distance, seeds 0-9, max angle to seed 0, deg)")
    nets = {}
    for path in sorted(Path("draco_cli/examples").glob("*.png")):
        cls = path.stem.split("_")[0]
        net = nets.setdefault(cls, Model(cls, 1))
        photo = read_photo(path)
        cam = load_intrinsics("draco-synth-128", None).for_image(photo.shape[1],
                                                                 photo.shape[0])
        maps = net.predict([photo], [cam.fx])[0]
        m = maps.pose_pixels
        src, dst = correspondences(maps["nocs"], m, np.where(m, maps["depth"], 0.0), cam.K)
        thr = net.ransac_threshold or THRESHOLD
        print(f"{path.name:15s} old {spread(src, dst, thr, False):6.1f}   "
              f"new, fixed distance (default) {spread(src, dst, thr, True, (1.0, 1.0)):6.1f}   "
              f"new, adaptive {spread(src, dst, thr, True):6.1f}")


def legacy(scenes: int) -> None:
    print(f"\n4. 16,384 points, noise 0.002, 30 % outliers, {scenes} scenes (medians)")
    rows = {"old": [], "new": [], "loop100": []}
    for r in range(scenes):
        rng = np.random.default_rng(r)
        nocs, cam, R, s, t, _ = scene(rng)
        for name in rows:
            t0 = time.perf_counter()
            if name == "loop100":
                s2, R2, t2 = loop_ransac(nocs, cam, np.random.default_rng(r))
            else:
                p = estimate_pose(nocs, cam, seed=r, lo=name == "new", adapt=ADAPTIVE)
                s2, R2, t2 = p.s, p.R, p.t
            dt = time.perf_counter() - t0
            rows[name].append((dt, rotation_error_deg(R2, R), abs(s2 - s) / s,
                               np.linalg.norm(t2 - t) / s))
    for name, vals in rows.items():
        ms, deg, ds, dt = (statistics.median(v[i] for v in vals) for i in range(4))
        print(f"{name:8s} median {ms * 1000:7.1f} ms   rotation {deg:7.3f} deg   "
              f"scale {ds * 100:6.3f} %   translation {dt * 100:6.3f} % of size")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=150, help="scenes per grid row")
    ap.add_argument("--stability-scenes", type=int, default=20)
    ap.add_argument("--legacy-scenes", type=int, default=15)
    ap.add_argument("--no-photos", action="store_true")
    args = ap.parse_args()
    grid(args.scenes)
    stability(args.stability_scenes)
    if not args.no_photos:
        photos()
    legacy(args.legacy_scenes)


if __name__ == "__main__":
    guard.run(main)
