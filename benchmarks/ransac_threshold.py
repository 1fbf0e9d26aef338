"""Pick the RANSAC inlier distance for a model's predicted depth, on the val split.

    python benchmarks/ransac_threshold.py --model car --data data/car [--split val] [--every 2]

The inlier distance (a fraction of the object size) should match the error
of the depth it is used with: 0.03 suits a sensor, a network's depth from one
photo is off by several percent. This runs the model through the runtime on
the split, puts its NOCS in the GT frame with one similarity fitted on the
same split (as `draco evaluate` does on its alignment split), and prints the
pose table of `draco evaluate` for each distance. The pick maximises the mean
of the table (four pose mAPs and 3D IoU 25 / 50); record it with
`draco export ... --ransac-threshold T`. Never tune on the test split.
"""
from __future__ import annotations

import argparse

import numpy as np

from split_maps import frame_fit, in_frame, predict_split, split_arguments

from draco_cli import evaluate as evaluation
from draco_cli.dataset import load_dataset
from draco_cli.runtime import Model
import guard

THRESHOLDS = (0.02, 0.03, 0.05, 0.07, 0.09, 0.12, 0.15)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="car")
    split_arguments(ap, every=2)
    args = ap.parse_args()
    info = load_dataset(args.data)
    net = Model(args.model, args.threads)
    views = predict_split(net, info, args.split, args.every)   # predicted once
    F = frame_fit(views)
    print(f"{args.model} on {args.split}: {len(views)} views; columns: "
          + ", ".join(f"({r} deg, {c} cm)" for r, c in evaluation.TABLE_POSE) + ", IoU 25, IoU 50, mean")
    best = None
    for t in THRESHOLDS:
        row = evaluation.Row()
        for d, v, m in views:
            evaluation.pose_scores(row, in_frame(F, m["nocs"]), m.pose_pixels, m["depth"], d.K,
                          d.T_world_cam[v], d.bbox_extent, v, t)
        s = evaluation.summarise(row)
        table = list(s["pose_map"].values()) + [s["iou_map"]["iou25"], s["iou_map"]["iou50"]]
        score = float(np.mean(table))
        print(f"threshold {t:.2f}: " + " ".join(f"{x:5.1f}" for x in table)
              + f"  mean {score:.1f}  median errors {s['rotation_error_median_deg']:.1f} deg "
              f"{s['translation_error_median_cm']:.1f} cm")
        if best is None or score > best[1]:
            best = (t, score)
    print(f"pick: --ransac-threshold {best[0]:g} (mean {best[1]:.1f})")


if __name__ == "__main__":
    guard.run(main)
