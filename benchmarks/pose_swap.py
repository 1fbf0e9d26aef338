"""Which predicted map limits the pose: swap one for the ground truth at a time.

    python benchmarks/pose_swap.py --model car --data data/car [--split test]

Runs the model on every 3rd instance of the split, every 5th view, and
estimates the pose (the model card's RANSAC inlier distance) from the
predicted NOCS, depth and mask, then with the true depth, the true NOCS or
the true mask in place of the predicted one. The model's NOCS is put in the
GT frame with one similarity fitted on the val split, as `draco evaluate`
does. Prints mAP at (30 deg, 15 cm) and (10 deg, 10 cm) and median errors.
"""
from __future__ import annotations

import argparse

import numpy as np

from split_maps import frame_fit, in_frame, predict_split

from draco_cli import evaluate as evaluation
from draco_cli.dataset import load_dataset
from draco_cli.geometry.pose import THRESHOLD
from draco_cli.runtime import Model
import guard


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="car")
    ap.add_argument("--data", required=True)
    ap.add_argument("--split", default="test")
    ap.add_argument("--threads", type=int, default=0)
    args = ap.parse_args()
    info = load_dataset(args.data)
    net = Model(args.model, args.threads)
    thr = net.ransac_threshold or THRESHOLD
    F = frame_fit(predict_split(net, info, "val", every=5, instance_step=3))
    rows = {k: evaluation.Row() for k in ("predicted", "true depth", "true NOCS", "true mask")}
    for d, v, m in predict_split(net, info, args.split, every=5, instance_step=3):
        pm = m.pose_pixels
        doc = in_frame(F, m["nocs"])
        both = pm & d.mask[v]            # true depth / NOCS exist inside the true mask only
        args_ = (d.K, d.T_world_cam[v], d.bbox_extent, v, thr)
        evaluation.pose_scores(rows["predicted"], doc, pm, m["depth"], *args_)
        evaluation.pose_scores(rows["true depth"], doc, both, d.depth[v], *args_)
        evaluation.pose_scores(rows["true NOCS"], d.nocs[v], both, m["depth"], *args_)
        evaluation.pose_scores(rows["true mask"], doc, d.mask[v], m["depth"], *args_)
    print(f"{args.model} on {args.split} (inlier distance {thr:g}):")
    for k, r in rows.items():
        s = evaluation.summarise(r)
        print(f"{k:>10}: {len(r.rot_err)} views, (30 deg, 15 cm) "
              f"{s['pose_map']['30deg_15cm']:.1f} %, (10 deg, 10 cm) "
              f"{s['pose_map']['10deg_10cm']:.1f} %, median {np.median(r.rot_err):.1f} deg "
              f"{np.median(r.tra_err):.1f} cm")


if __name__ == "__main__":
    guard.run(main)
