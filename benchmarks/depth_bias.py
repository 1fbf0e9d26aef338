"""How far off a model's depth is, as a factor, on instances it trained on and on new ones.

    python benchmarks/depth_bias.py --data data/car --split val [--every 4] MODEL...

Per view, the median of predicted / true depth over the true mask eroded by 2 pixels
(edge pixels mix the object with the background); the table gives the median over views
and the 10th and 90th percentiles. Run it on the train split and on val: a model whose
depth is right on its training instances and too far on new ones carries that factor into
every pose's distance (draco_cli.depth_calibration measures it from camera poses alone).
Ground-truth depth is read here to measure, never to choose.
"""
from __future__ import annotations

import argparse

import cv2
import numpy as np

from split_maps import predict_split, split_arguments

from draco_cli.dataset import load_dataset
from draco_cli.runtime import Model
import guard


def depth_ratio(pred: np.ndarray, gt: np.ndarray, mask: np.ndarray, erode: int = 2
                ) -> float | None:
    """Median of pred / gt (H, W) over mask (H, W) bool eroded by erode pixels; None when
    fewer than 20 pixels are left."""
    k = np.ones((2 * erode + 1, 2 * erode + 1), np.uint8)
    inner = cv2.erode(mask.astype(np.uint8), k).astype(bool) & (gt > 0)
    if inner.sum() < 20:
        return None
    return float(np.median(pred[inner] / gt[inner]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="+")
    split_arguments(ap, every=4)
    ap.add_argument("--instance-step", type=int, default=1,
                    help="every n-th instance of the split (the train split is large)")
    args = ap.parse_args()
    info = load_dataset(args.data)
    print(f"{args.data} {args.split}, every {args.instance_step}th instance, every "
          f"{args.every}th view: predicted / true depth inside the mask")
    print("| model | card depth scale | views | median | 10th percentile | 90th percentile |")
    print("|---|---|---|---|---|---|")
    for name in args.models:
        net = Model(name, args.threads)
        views = predict_split(net, info, args.split, args.every, args.instance_step)
        r = [depth_ratio(m.depth, d.depth[v], d.mask[v]) for d, v, m in views]
        r = np.array([x for x in r if x is not None])
        p10, p50, p90 = np.percentile(r, [10, 50, 90]) if len(r) else (np.nan,) * 3
        print(f"| {name} | {net.depth_scale:.4f} | {len(r)} | {p50:.4f} | {p10:.4f} | "
              f"{p90:.4f} |", flush=True)


if __name__ == "__main__":
    guard.run(main)
