"""Render throughput of `draco render` (issue goal at 128x128, 2 workers: >= 100 views/s,
10,000 views in < 3 minutes) and dataset size on disk per 1,000 views.

    python benchmarks/render_speed.py                      # 3 runs of 20 instances x 50 views
    python benchmarks/render_speed.py --instances 200 --repeats 1   # the 10,000-view run
    python benchmarks/render_speed.py --randomize none            # the first generator
    python benchmarks/render_speed.py --cpu --instances 4         # CPU ms per view, 1 process
    python benchmarks/render_speed.py --cpu --no-antialias        # what edge supersampling costs

--cpu renders in this process and reports CPU time per view (process time, so
other load on the machine does not change it); wall-clock views/s need a quiet
machine.

Prints the median over repeats. Runs the same code path as the CLI.
"""
from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from draco_cli.synth.generate import RenderSettings, parse_stages, render_dataset
import guard


def folder_bytes(root: Path) -> int:
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--category", default="car")
    ap.add_argument("--instances", type=int, default=20)
    ap.add_argument("--views", type=int, default=50)
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    # Not /tmp by default: on the development machine each file created in
    # /tmp costs 0.6 ms against 0.03 ms in the work tree (same ext4 disk).
    ap.add_argument("--dir", default=".", help="where to create the temporary datasets")
    ap.add_argument("--randomize", default="all", help="stages, as draco render --randomize")
    ap.add_argument("--cpu", action="store_true", help="CPU ms per view in one process")
    ap.add_argument("--no-antialias", dest="antialias", action="store_false",
                    help="without edge supersampling (not a draco render option: what it costs)")
    args = ap.parse_args()
    stages = parse_stages(args.randomize)
    if args.cpu:
        return cpu_per_view(args, stages)
    rates, sizes, secs = [], [], []
    for r in range(args.repeats):
        tmp = Path(tempfile.mkdtemp(prefix=".draco-bench-", dir=args.dir))
        try:
            s = RenderSettings(args.category, args.instances, args.views, args.size, args.size,
                               seed=r, randomize=stages, antialias=args.antialias)
            t0 = time.perf_counter()
            n = render_dataset(s, tmp / "ds", workers=args.workers)
            dt = time.perf_counter() - t0
            rates.append(n / dt)
            secs.append(dt)
            sizes.append(folder_bytes(tmp / "ds") / n * 1000 / 2**20)
            print(f"run {r}: {n} views in {dt:.1f} s = {n / dt:.1f} views/s, "
                  f"{sizes[-1]:.1f} MiB per 1000 views")
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    print(f"median: {statistics.median(rates):.1f} views/s "
          f"({args.category}, {args.size}x{args.size}, {args.workers} workers, "
          f"{args.instances * args.views} views per run, {statistics.median(secs):.1f} s); "
          f"{statistics.median(sizes):.1f} MiB per 1000 views")


def cpu_per_view(args, stages) -> None:
    """Median over repeats of CPU ms per view, rendering in this process (one thread)."""
    import cv2

    from draco_cli.synth.backgrounds import photos
    from draco_cli.synth.generate import render_instance

    cv2.setNumThreads(1)
    photos()   # decoded once, as each worker does up front
    ms = []
    for r in range(args.repeats):
        s = RenderSettings(args.category, args.instances, args.views, args.size, args.size,
                           seed=r, randomize=stages, antialias=args.antialias)
        tmp = Path(tempfile.mkdtemp(prefix=".draco-bench-", dir=args.dir))
        try:
            t0 = time.process_time()
            for i in range(args.instances):
                render_instance(s, i, tmp, threads=1)
            ms.append(1000 * (time.process_time() - t0) / (args.instances * args.views))
            print(f"run {r}: {ms[-1]:.2f} ms CPU per view")
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    print(f"median: {statistics.median(ms):.2f} ms CPU per view ({args.category}, "
          f"{args.size}x{args.size}, randomize {','.join(stages) or 'none'}"
          f"{'' if args.antialias else ', no anti-aliasing'})")


if __name__ == "__main__":
    guard.run(main)
