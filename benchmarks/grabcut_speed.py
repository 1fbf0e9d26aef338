"""What snapping the mask costs: GrabCut on the 640x480 photo of predict_speed.py.

    python benchmarks/grabcut_speed.py [--runs 15] [--threads 1] [--photo P] [--models car]

For each model: the median time of draco_cli.segment.grabcut_foreground with the card's
band (its max_side included), beside that of the model's own prediction (Model.predict
without the snap, mirror averaging as the card says), in one process; then variants
(the 256-px cut of sessions 10-33, a window, a smaller side, session 34's large cut) with
their time and their mask's IoU with the card's. --photo: another photo (a real one: larger than 256 px, so
max_side matters). Stop other jobs first.
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from predict_speed import write_photo

from draco_cli.files import read_photo
from draco_cli.runtime import Model
from draco_cli.segment import grabcut_foreground
import guard

VARIANTS = ({"max_side": None}, {"window": True}, {"max_side": None, "window": True},
            {"side": 192, "max_side": None}, {"side": 192, "max_side": None, "window": True},
            {"large": None, "fill_holes": False})   # the last: session 34's large cut


def median_ms(fn, runs: int) -> tuple[float, float, float]:
    t = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        t.append(1e3 * (time.perf_counter() - t0))
    return statistics.median(t), min(t), max(t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=15)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--photo", type=Path, default=None)
    ap.add_argument("--models", default="car,airplane")
    args = ap.parse_args()
    img = read_photo(args.photo or write_photo(Path(tempfile.mkdtemp()) / "photo.png"))
    print(f"{img.shape[1]}x{img.shape[0]} photo")
    for name in args.models.split(","):
        net = Model(name, args.threads, grabcut=False)
        band = Model(name, args.threads, grabcut=True).grabcut
        mask = net.predict([img])[0].mask
        g = median_ms(lambda: grabcut_foreground(img, mask, **band), args.runs)
        p = median_ms(lambda: net.predict([img]), args.runs)
        print(f"{name}: grabcut {g[0]:.1f} ms (range {g[1]:.1f}-{g[2]:.1f}), band {band}; "
              f"predict without it {p[0]:.1f} ms (range {p[1]:.1f}-{p[2]:.1f})")
        ref = grabcut_foreground(img, mask, **band)
        for variant in VARIANTS:
            kw = {**band, **variant}
            t = median_ms(lambda: grabcut_foreground(img, mask, **kw), args.runs)
            cut = grabcut_foreground(img, mask, **kw)
            agree = (cut & ref).sum() / max((cut | ref).sum(), 1)
            print(f"  {variant}: {t[0]:.1f} ms, IoU with the card's mask {agree:.4f}")


if __name__ == "__main__":
    guard.run(main)
