"""Time of one photo through the runtime (`Model.predict`) per model: the network alone,
with the GrabCut snap, and with the snap and the isolating pass (`--isolate`), to weigh
a model's input size or a test-time option against what it costs.

    python benchmarks/photo_cost.py MODEL [MODEL ...] [--photo P] [--runs 10] [--threads 2]

MODEL: a shipped name or an .onnx path; each card's own mirror-averaging choice is kept.
Prints the median of --runs calls after one warm-up call.
"""
from __future__ import annotations

import argparse

from draco_cli.files import read_photo
from draco_cli.runtime import Model
from timing import ROOT, median_s
import guard

EXAMPLE = ROOT / "draco_cli" / "examples" / "car_a.png"


def median_ms(net: Model, img, runs: int) -> float:
    return 1000 * median_s(lambda: net.predict([img]), runs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="+")
    ap.add_argument("--photo", default=str(EXAMPLE))
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    img = read_photo(args.photo)
    for m in args.models:
        net = Model(m, args.threads, grabcut=False, isolate=False)
        alone = median_ms(net, img, args.runs)
        net.set_grabcut(True)
        snapped = median_ms(net, img, args.runs)
        net.set_isolate(True)
        isolated = median_ms(net, img, args.runs)
        print(f"{m}: network {alone:.1f} ms, with GrabCut {snapped:.1f} ms, and isolated "
              f"{isolated:.1f} ms "
              f"({img.shape[1]}x{img.shape[0]} photo, {args.threads} threads, "
              f"median of {args.runs})")


if __name__ == "__main__":
    guard.run(main)
