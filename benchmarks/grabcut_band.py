"""Pick the GrabCut seed band of a model (draco_cli.segment), on the val split.

    python benchmarks/grabcut_band.py --model car --data data/car [--split val] [--every 4]
        [--bands 0.1,0.9:0.01,0.99] [--side 256] [--max-sides 384,768] [--window]
        [--relative | --relative-only] [--iterations 3,5] [--largest] [--fill-holes]

Runs the model (its card's other test-time options, mirror averaging included) on
every --every-th view of the split once, then snaps each mask with every band
(sure background below LO, sure object above HI) and prints the mean mask IoU over
the views against the rendered masks, with a 95 % bootstrap interval over instances,
beside the network's own mask (probability > 0.5). Pose does not depend on the band
(it uses the network's own pixels, Maps.pose_pixels). The pick maximises the mean over
a category's val splits; record it with `draco export M.onnx -o M.onnx --grabcut LO,HI`.
--relative adds, for each band, the band read as fractions of each view's highest mask
probability (segment.grabcut_foreground's relative; session 19). --largest adds, for
each band, the snapped mask's largest connected piece (refine.largest_component, the
crop pass's own; measured in session 13, not adopted by either card). --fill-holes adds,
for each, the snapped mask with its holes taken in (segment.filled; session 35). --max-sides cuts
each view larger than --side at its own size up to each longer side given
(segment.working_side; session 34); a 128-px render is cut as without it.
Never tune on the test split.
"""
from __future__ import annotations

import argparse
import itertools

import numpy as np

from split_maps import split_arguments

from draco_cli.bootstrap import bootstrap_interval, resample_groups
from draco_cli.dataset import load_dataset, load_instance
from draco_cli.metrics import mask_overlap
from draco_cli.runtime import Model
from draco_cli.refine import largest_component
from draco_cli.segment import ITERATIONS, SIDE, filled, grabcut_foreground
import guard

BANDS = "0.2,0.8:0.1,0.9:0.05,0.95:0.03,0.97:0.01,0.99"


def parse_bands(text: str) -> list[tuple[float, float]]:
    """'LO,HI:LO,HI:...' -> [(LO, HI), ...]"""
    return [tuple(float(x) for x in band.split(",")) for band in text.split(":")]


def iou(pred: np.ndarray, truth: np.ndarray) -> float:
    inter, union = mask_overlap(pred, truth)
    return inter / max(union, 1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="car")
    split_arguments(ap, every=4)
    ap.add_argument("--bands", type=parse_bands, default=parse_bands(BANDS),
                    help=f"seed bands to try, LO,HI:LO,HI:... (default {BANDS})")
    ap.add_argument("--side", type=int, default=SIDE, help="GrabCut's longer side")
    ap.add_argument("--max-sides", type=lambda t: [int(v) for v in t.split(",")],
                    default=[None], help="S,S,...: also photos larger than --side cut at "
                    "their own size up to each longer side S (segment.working_side)")
    ap.add_argument("--iterations", type=lambda t: [int(v) for v in t.split(",")],
                    default=[ITERATIONS],
                    help=f"N,N,...: GrabCut's rounds (default {ITERATIONS})")
    ap.add_argument("--window", action="store_true",
                    help="cut in a window around the free pixels (segment.window_box)")
    ap.add_argument("--relative", action="store_true",
                    help="also each band read relative to the photo's highest probability")
    ap.add_argument("--relative-only", action="store_true",
                    help="each band read relative to the photo's highest probability only")
    ap.add_argument("--largest", action="store_true",
                    help="also each band's mask reduced to its largest connected piece")
    ap.add_argument("--fill-holes", action="store_true",
                    help="also each band's mask with its holes filled (segment.filled)")
    args = ap.parse_args()
    relatives = (True,) if args.relative_only else (False, True)[:1 + args.relative]
    info = load_dataset(args.data)
    net = Model(args.model, args.threads, grabcut=False)
    scores, groups = {"network": []}, []
    for g, name in enumerate(info.split(args.split)):
        d = load_instance(info, name, ground_truth=False)
        views = range(0, len(d.rgb), args.every)
        images = [d.rgb[v].astype(np.float32) / 255 for v in views]
        for v, img, m in zip(views, images, net.predict(images, [float(d.K[0, 0])] * len(images))):
            groups.append(g)
            scores["network"].append(iou(m.foreground, d.mask[v]))
            for (lo, hi), relative, top, rounds in itertools.product(
                    args.bands, relatives, args.max_sides, args.iterations):
                cut = grabcut_foreground(img, m.mask, lo, hi, side=args.side,
                                         iterations=rounds, window=args.window,
                                         relative=relative, max_side=top)
                key = (f"{lo:g},{hi:g}" + (",relative" if relative else "")
                       + (f",max={top}" if top else "")
                       + (f",rounds={rounds}" if len(args.iterations) > 1 else ""))
                scores.setdefault(key, []).append(iou(cut, d.mask[v]))
                if args.largest:
                    scores.setdefault(f"{key},largest", []).append(
                        iou(largest_component(cut), d.mask[v]))
                if args.fill_holes:
                    scores.setdefault(f"{key},filled", []).append(iou(filled(cut), d.mask[v]))
    groups = np.asarray(groups)
    draws = resample_groups(int(groups.max()) + 1)
    print(f"{args.model} on {args.data} {args.split}: {len(groups)} views of "
          f"{groups.max() + 1} instances; mask IoU [95 % interval over instances]")
    best = max((k for k in scores if k != "network"), key=lambda k: np.mean(scores[k]))
    for k, s in scores.items():
        s = np.asarray(s)
        lo, hi = bootstrap_interval(lambda idx: float(s[idx].mean()), groups, draws)
        print(f"  {k:>18s}  {s.mean():.4f} [{lo:.4f}, {hi:.4f}]{'  <- best' if k == best else ''}")


if __name__ == "__main__":
    guard.run(main)
