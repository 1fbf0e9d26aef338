"""Pose estimation speed and accuracy on 16,384 correspondences with 30 % outliers.

    python benchmarks/pose_speed.py [--repeats 15]

Compares draco's vectorised RANSAC (draco_cli.pose.estimate_pose) with a plain
loop of 100 Umeyama hypotheses scored by their summed residual, the way the
NOCS reference code does it (sampling with replacement, no early stop), on the
same points. Prints medians over repeats (different random scenes).
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from draco_cli.metrics import rotation_error_deg
from draco_cli.pose import estimate_pose, umeyama


def scene(rng: np.random.Generator, n: int = 16384, outliers: float = 0.3):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    R = q * np.sign(np.linalg.det(q))
    s, t = rng.uniform(0.5, 2.0), rng.uniform(-1, 1, 3) + [0, 0, 3]
    nocs = 0.5 + rng.uniform(-0.5, 0.5, (n, 3)) * [0.4, 0.3, 0.9]
    cam = s * (nocs - 0.5) @ R.T + t + rng.normal(0, 0.002 * s, (n, 3))
    k = int(outliers * n)
    idx = rng.choice(n, k, replace=False)
    cam[idx] = rng.uniform(cam.min(0), cam.max(0), (k, 3))
    return nocs, cam, R, s, t


def loop_ransac(nocs, cam, rng, iterations: int = 100):
    """Reference-style RANSAC: 100 hypotheses, each scored by its total residual."""
    src = nocs - 0.5
    best, best_model = np.inf, None
    for _ in range(iterations):
        idx = rng.integers(0, len(src), 3)        # with replacement, as the reference
        try:
            s, R, t = umeyama(src[idx], cam[idx])
        except ValueError:
            continue
        resid = np.linalg.norm(s * src @ R.T + t - cam, axis=1).sum()
        if resid < best:
            best, best_model = resid, (s, R, t)
    return best_model


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args()
    rows = {"draco": [], "loop100": []}
    for r in range(args.repeats):
        rng = np.random.default_rng(r)
        nocs, cam, R, s, t = scene(rng)
        t0 = time.perf_counter()
        pose = estimate_pose(nocs, cam, seed=r)
        dt = time.perf_counter() - t0
        rows["draco"].append((dt, rotation_error_deg(pose.R, R), abs(pose.s - s) / s,
                              np.linalg.norm(pose.t - t) / s))
        t0 = time.perf_counter()
        s2, R2, t2 = loop_ransac(nocs, cam, np.random.default_rng(r))
        dt = time.perf_counter() - t0
        rows["loop100"].append((dt, rotation_error_deg(R2, R), abs(s2 - s) / s,
                                np.linalg.norm(t2 - t) / s))
    for name, vals in rows.items():
        ms, deg, ds, dt = (statistics.median(v[i] for v in vals) for i in range(4))
        print(f"{name:8s} median {ms * 1000:7.1f} ms   rotation {deg:7.3f} deg   "
              f"scale {ds * 100:6.3f} %   translation {dt * 100:6.3f} % of size "
              f"(16,384 points, 30 % outliers, {args.repeats} scenes)")


if __name__ == "__main__":
    main()
