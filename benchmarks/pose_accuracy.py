"""Pose from ground-truth NOCS + mask + depth on a rendered test split.

    python benchmarks/pose_accuracy.py --data DIR [--split test]
    python benchmarks/pose_accuracy.py            # renders 20 cars x 50 views at 128x128 first

The numbers bound what the model's maps can reach: with exact maps the
pose must match the dataset's camera poses (quantisation of the 16-bit
maps and RANSAC are all that is left). Prints medians and maxima.
"""
from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

import numpy as np

from draco_cli.dataset import load_dataset, load_instance
from draco_cli.metrics import iou_3d, rotation_error_deg
from draco_cli.geometry.pose import DegenerateError, correspondences, estimate_pose
import guard


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data")
    ap.add_argument("--split", default="test")
    args = ap.parse_args()
    tmp = None
    if args.data is None:
        from draco_cli.synth.generate import RenderSettings, render_dataset

        tmp = Path(tempfile.mkdtemp(prefix=".draco-bench-", dir="."))
        args.data = tmp / "ds"
        render_dataset(RenderSettings("car", 20, 50, 128, 128, seed=0), args.data, workers=2)
    try:
        info = load_dataset(args.data)
        rot, tra, sca, iou = [], [], [], []
        for name in info.split(args.split):
            d = load_instance(info, name)
            for v in range(len(d.rgb)):
                src, dst = correspondences(d.nocs[v], d.mask[v], d.depth[v], d.K)
                try:
                    pose = estimate_pose(src, dst, seed=v)
                except DegenerateError:          # no pose: counted as a failed view
                    rot.append(np.inf), tra.append(np.inf), sca.append(np.inf), iou.append(0.0)
                    continue
                T = np.linalg.inv(d.T_world_cam[v])
                rot.append(rotation_error_deg(pose.R, T[:3, :3]))
                tra.append(np.linalg.norm(pose.t - T[:3, 3]) / np.linalg.norm(T[:3, 3]))
                sca.append(abs(pose.s - d.diagonal) / d.diagonal)
                extent = 2 * np.abs(d.nocs[v][d.mask[v]] - 0.5).max(0) * d.diagonal
                iou.append(iou_3d(pose.R, pose.t, pose.size, T[:3, :3], T[:3, 3], extent))
        print(f"{args.split} split of {info.root} ({len(rot)} views): rotation median "
              f"{np.median(rot):.4f} max {np.max(rot):.4f} deg; translation median "
              f"{np.median(tra) * 100:.4f} max {np.max(tra) * 100:.4f} % of the distance; "
              f"scale median {np.median(sca) * 100:.4f} max {np.max(sca) * 100:.4f} %; "
              f"box IoU (vs the view's visible extent) median {np.median(iou):.4f}")
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    guard.run(main)
