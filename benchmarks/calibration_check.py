"""Does the depth calibration's camera-pose fit find the factor the ground truth would?

    python benchmarks/calibration_check.py --data data/val33-car-plain --split train MODEL...

Per instance of the split, with the model's depth unscaled: k, the factor that makes the
posed centres agree across the views (what `draco export --depth-calibration` takes the
median of; camera poses only), and g, the factor that puts the posed centres at their true
distance (the median over views of true / predicted distance along the true viewing ray;
ground truth, read here to measure, never to choose). The table gives both medians over
instances, their correlation and the spread of k / g: an unbiased fit has k / g near 1,
and the card's own scale against median g says how well it suits these instances.
"""
from __future__ import annotations

import argparse

import numpy as np

from pose_tail import ray_errors
from split_maps import split_arguments

from draco_cli.dataset import load_dataset, load_instance
from draco_cli.depth_calibration import centres_scale, posed_centres
from draco_cli.runtime import Model
import guard


def true_distance_factor(T_world_cam: np.ndarray, centres: np.ndarray) -> float:
    """Median over views of the true distance over the predicted one along the true ray:
    T_world_cam (P, 4, 4) the cameras, centres (P, 3) the posed object centres in them (the
    object's origin is the world's)."""
    t_true = np.linalg.inv(T_world_cam)[:, :3, 3]
    dist = np.linalg.norm(t_true, axis=1)
    along, _ = ray_errors(centres, t_true)
    return float(np.median(dist / (dist + along)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="+")
    split_arguments(ap, every=1)
    args = ap.parse_args()
    info = load_dataset(args.data)
    names = info.split(args.split)
    views = "every view" if args.every == 1 else f"every {args.every}th view"
    print(f"{args.data} {args.split}: {len(names)} instances, {views}; "
          "k = pose-consistency factor, g = ground-truth factor (depth unscaled)")
    print("| model | card scale | instances | median k | median g | corr(k, g) | k / g median "
          "[10th, 90th] |")
    print("|---|---|---|---|---|---|---|")
    for name in args.models:
        net = Model(name, args.threads)
        card, net.depth_scale = net.depth_scale, 1.0
        k, g = [], []
        for inst in names:
            d = load_instance(info, inst, ground_truth=False)
            poses, centres = posed_centres(net, d, list(range(0, len(d.rgb), args.every)))
            scale = centres_scale(poses, centres)
            if scale is not None:
                k.append(scale)
                g.append(true_distance_factor(poses, centres))
        k, g = np.array(k), np.array(g)
        lo, mid, hi = np.percentile(k / g, [10, 50, 90])
        print(f"| {name} | {card:.4f} | {len(k)} | {np.median(k):.4f} | {np.median(g):.4f} | "
              f"{np.corrcoef(k, g)[0, 1]:.3f} | {mid:.4f} [{lo:.3f}, {hi:.3f}] |", flush=True)


if __name__ == "__main__":
    guard.run(main)
