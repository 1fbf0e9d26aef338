"""C3DPO on a split: reprojection error, canonical consistency, and the paper's Fig. 6.

    python benchmarks/c3dpo_eval.py --data data/car --c3dpo runs/car-c3dpo/c3dpo.pt \
        [--split test] [--keypoint 0] [--figure docs/img/c3dpo_car.png]

Canonical consistency aligns the predicted canonical keypoints of all views
to the GT keypoints in NOCS with one similarity (reflection allowed; see
draco_cli.train.c3dpo_fit.evaluate) and reports the mean keypoint error in
NOCS units; the same for the camera-frame shapes shows what canonicalization
removes. The figure is a keypoint's distribution before and after.
"""
from __future__ import annotations

import argparse

from draco_cli import files
from draco_cli.dataset import load_dataset
from draco_cli.train import c3dpo
from draco_cli.train.c3dpo_fit import evaluate, histogram_figure
import guard


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--c3dpo", required=True)
    ap.add_argument("--split", default="test")
    ap.add_argument("--keypoint", type=int, default=0)
    ap.add_argument("--figure")
    args = ap.parse_args()
    info = load_dataset(args.data)
    model, _ = c3dpo.load(args.c3dpo)
    r = evaluate(model, info, args.split)
    print(f"{args.split} split, {r['views']} views: reprojection {r['reprojection']:.4f} "
          f"(normalised) = {r['reprojection_px']:.2f} px; canonical keypoint error mean "
          f"{r['canonical_kp_error']:.4f} median {r['canonical_kp_error_median']:.4f} NOCS "
          f"units (camera-frame shapes: {r['camera_frame_kp_error']:.4f}); learned frame "
          f"mirrored: {r['reflection']}")
    if args.figure:
        files.write_png(args.figure, histogram_figure(model, info, args.split, args.keypoint))
        print(f"wrote {args.figure}")


if __name__ == "__main__":
    guard.run(main)
