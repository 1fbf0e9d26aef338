"""Fusing the NOCS maps of 50 views (128x128) into a PLY (goal: under 1 s).

    python benchmarks/fuse_speed.py [--repeats 5]

Renders one car instance (50 views) once, then times reading the maps,
fusing (with cleaning) and writing the PLY, in-process (imports excluded).
Prints the median.
"""
from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from draco_cli.fuse import collect_views, fuse, view_points, write_ply
from draco_cli.synth.generate import RenderSettings, render_dataset
import guard


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix=".draco-bench-", dir="."))
    try:
        render_dataset(RenderSettings("car", 1, 50, 128, 128, seed=0), tmp / "ds")
        folder = tmp / "ds" / "car_00000"
        times, n = [], 0
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            views = collect_views([str(folder)])
            pts = [view_points(v) for v in views]
            P, C, stats = fuse([p for p, _ in pts], [c for _, c in pts], clean=True)
            write_ply(tmp / "car.ply", P, C)
            times.append(time.perf_counter() - t0)
            n = stats["points_out"]
        print(f"fuse: median {statistics.median(times):.3f} s for {len(views)} views of 128x128 "
              f"({n} points, statistical cleaning on)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    guard.run(main)
