"""Where a model's poses miss (30 deg, 15 cm) on a split: flips, other rotations, translation.

    python benchmarks/pose_tail.py --data data/car [--split val] [--every 4] MODEL...

Runs `draco evaluate`'s measurement (the card's test-time defaults, the frame fitted on the
same split) and sorts each view's pose into: within (30 deg, 15 cm), rotation off by more
than 150 deg (a front/back flip), rotation off by 30 to 150 deg, rotation within 30 deg but
translation past 15 cm, or no pose; then, for the distance, the error along the viewing
ray and the predicted size against the true one. The mAP of `draco evaluate` ranks views
by the RANSAC inlier ratio; these shares count every view once, so two models with similar
shares can still differ in mAP when their misses are the confident ones. Never run on the
test split to choose.
"""
from __future__ import annotations

import argparse

import numpy as np

from split_maps import split_arguments

from draco_cli import evaluate as evaluation
from draco_cli.dataset import load_dataset
from draco_cli.runtime import Model
import guard


def tail_shares(rot_deg: np.ndarray, trans_cm: np.ndarray) -> dict[str, float]:
    """Percent of views (N,) in each kind of result, from rotation (deg) and translation (cm)
    errors (inf where no pose was found)."""
    found = np.isfinite(rot_deg)
    rot_ok = rot_deg <= 30
    return {"within": 100 * np.mean(rot_ok & (trans_cm <= 15)),
            "flip": 100 * np.mean(found & (rot_deg > 150)),
            "rot 30-150": 100 * np.mean(found & (rot_deg > 30) & (rot_deg <= 150)),
            "t > 15 cm": 100 * np.mean(rot_ok & (trans_cm > 15)),
            "no pose": 100 * np.mean(~found)}


def ray_errors(t_pred: np.ndarray, t_true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(along, across) (N,): the translation error t_pred - t_true (N, 3) split into its
    part along the true viewing ray (positive: too far) and the distance across it."""
    ray = t_true / np.linalg.norm(t_true, axis=1, keepdims=True)
    err = t_pred - t_true
    along = np.einsum("ni,ni->n", err, ray)
    return along, np.linalg.norm(err - along[:, None] * ray, axis=1)


def distance_table(poses: list[dict]) -> dict[str, float]:
    """Where the translation goes wrong, from draco evaluate's per-view poses (views without
    a pose skipped): the along-ray error's median and the share of >15 cm misses that are
    too near (cm, %), and the predicted over true box size, its median and its correlation
    with the true size (a network that predicts one size for every object gives -1)."""
    found = [p for p in poses if p["pred"]]
    tp = np.array([p["pred"][0]["t"] for p in found], float)
    tt = np.array([p["gt"][0]["t"] for p in found], float)
    size = np.array([np.linalg.norm(p["gt"][0]["size"]) for p in found])
    ratio = np.array([np.linalg.norm(p["pred"][0]["size"]) for p in found]) / size
    along, _ = ray_errors(tp, tt)
    miss = np.linalg.norm(tp - tt, axis=1) > 0.15
    near = 100 * float(np.mean(along[miss] < 0)) if miss.any() else np.nan
    return {"along median (cm)": 100 * float(np.median(along)), "misses too near (%)": near,
            "size ratio median": float(np.median(ratio)),
            "corr(ratio, true size)": float(np.corrcoef(ratio, size)[0, 1])}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="+")
    split_arguments(ap, every=4)
    args = ap.parse_args()
    info = load_dataset(args.data)
    print(f"{args.data} {args.split}, every {args.every}th view; shares of views (%)")
    print("| model | views | mAP (30 deg, 15 cm) | within | flip > 150 | rotation 30-150 "
          "| rotation ok, translation > 15 cm | no pose | translation, 90th percentile |")
    print("|---|---|---|---|---|---|---|---|---|")
    distances = {}
    for name in args.models:
        net = Model(name, args.threads)
        report = evaluation.run(net, info, args.split, args.split, every=args.every,
                                resamples=0)
        row = report.rows["model"]
        rot, trans = np.array(row.rot_err), np.array(row.tra_err)
        s = tail_shares(rot, trans)
        p90 = np.percentile(trans[np.isfinite(trans)], 90) if np.isfinite(trans).any() else np.nan
        print(f"| {name} | {len(rot)} | {report.summary['model']['pose_map']['30deg_15cm']:.1f} | "
              + " | ".join(f"{v:.1f}" for v in s.values()) + f" | {p90:.1f} cm |", flush=True)
        distances[name] = distance_table(row.poses)
    print("\nThe distance: translation error along the true viewing ray (median; share of the "
          "> 15 cm misses that are too near), predicted / true box size\n")
    print("| model | " + " | ".join(next(iter(distances.values()))) + " |")
    print("|---|---|---|---|---|")
    for name, d in distances.items():
        print(f"| {name} | {d['along median (cm)']:.1f} | {d['misses too near (%)']:.0f} | "
              f"{d['size ratio median']:.3f} | {d['corr(ratio, true size)']:.2f} |")


if __name__ == "__main__":
    guard.run(main)
