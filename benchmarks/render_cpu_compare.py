"""CPU ms per view of `draco render`'s instance renderer, another version's code against this
one, in one process, instance by instance in turn (so that both see the same load on a busy
machine; the ratio is the figure to read).

    git worktree add /tmp/old <commit>
    python benchmarks/render_cpu_compare.py /tmp/old/draco_cli            # car, randomized
    python benchmarks/render_cpu_compare.py /tmp/old/draco_cli --category airplane --rounds 2
    python benchmarks/render_cpu_compare.py /tmp/old/draco_cli --randomize none

The other version's package is copied under another name (its imports are relative).
"""
from __future__ import annotations

import argparse
import importlib
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path
import guard


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", help="the other version's draco_cli folder")
    ap.add_argument("--category", default="car")
    ap.add_argument("--instances", type=int, default=4)
    ap.add_argument("--views", type=int, default=50)
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--randomize", default="all")
    ap.add_argument("--dir", default=".", help="where to create the temporary datasets")
    args = ap.parse_args()
    import cv2

    cv2.setNumThreads(1)
    work = Path(tempfile.mkdtemp(prefix=".draco-cmp-", dir=args.dir))
    try:
        shutil.copytree(args.old, work / "pkg" / "draco_old")
        sys.path.insert(0, str(work / "pkg"))
        from draco_cli.synth.render import import_open3d

        import_open3d()   # once, before any timing
        versions = {name: (importlib.import_module(f"{pkg}.synth.generate"),
                           importlib.import_module(f"{pkg}.synth.backgrounds"))
                    for name, pkg in (("old", "draco_old"), ("new", "draco_cli"))}
        for pkg in ("draco_old", "draco_cli"):   # the modules render_instance imports lazily
            for mod in ("airplane", "capture", "car", "framing", "occluders", "render", "scene",
                        "shading"):
                importlib.import_module(f"{pkg}.synth.{mod}")
        for _, backgrounds in versions.values():
            backgrounds.photos()   # decoded once, as each worker does up front
        ms = {name: [] for name in versions}
        for r in range(args.rounds):
            cpu = dict.fromkeys(versions, 0.0)
            for i in range(args.instances):
                order = list(versions) if (i + r) % 2 == 0 else list(versions)[::-1]
                for name in order:
                    g = versions[name][0]
                    s = g.RenderSettings(args.category, args.instances, args.views, args.size,
                                         args.size, seed=100 + r,
                                         randomize=g.parse_stages(args.randomize))
                    out = work / f"{name}-{r}"
                    out.mkdir(exist_ok=True)
                    t0 = time.process_time()
                    g.render_instance(s, i, out, threads=1)
                    cpu[name] += time.process_time() - t0
            for name in versions:
                ms[name].append(1000 * cpu[name] / (args.instances * args.views))
            print(f"round {r}: old {ms['old'][-1]:.2f}, new {ms['new'][-1]:.2f} ms CPU per view"
                  f" (ratio {ms['new'][-1] / ms['old'][-1]:.3f})", flush=True)
        old, new = statistics.median(ms["old"]), statistics.median(ms["new"])
        print(f"median: old {old:.2f}, new {new:.2f} ms CPU per view, ratio {new / old:.3f} "
              f"({args.category}, {args.size}x{args.size}, randomize {args.randomize}, "
              f"{args.instances} x {args.views} views x {args.rounds} rounds)")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    guard.run(main)
