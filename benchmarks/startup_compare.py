"""Whole `draco predict` processes of an earlier commit's code against the working tree's,
interleaved, on the 640x480 photo of predict_speed.py.

    python benchmarks/startup_compare.py [--baseline bcbb6cd] [--runs 9] [--model car]

Each side is draco_cli/ as `git archive` gives it (the working tree's: copied), byte-
compiled as `pip install` leaves a package, run as `python -m draco_cli` with PYTHONPATH
on it from a folder without draco_cli/ (so that neither is the editable checkout). The
sides alternate run by run, so that drift in the machine's speed falls on both; the
first round of each fills its graph cache and is left out. Stop other jobs first
(`kill -STOP PID`, `kill -CONT PID` after). Prints medians and ranges.
"""
from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from predict_speed import write_photo
from timing import ROOT, extract_package
import guard


def checkout(ref: str | None, into: Path) -> Path:
    """draco_cli/ at git ref (None: the working tree) under into/, byte-compiled."""
    into.mkdir(parents=True)
    if ref is None:
        shutil.copytree(ROOT / "draco_cli", into / "draco_cli",
                        ignore=shutil.ignore_patterns("__pycache__"))
    else:
        extract_package(ref, into)
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(into)], check=True)
    return into


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default="bcbb6cd", help="git ref of the earlier code")
    ap.add_argument("--runs", type=int, default=9)
    ap.add_argument("--model", default=str(ROOT / "models" / "car.onnx"))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        photo = write_photo(d / "photo640x480.png")
        cases = {f"{args.baseline}": (checkout(args.baseline, d / "old"), []),
                 "working tree": (checkout(None, d / "new"), []),
                 "working tree, --no-flip": (d / "new", ["--no-flip"]),
                 "working tree, --no-grabcut": (d / "new", ["--no-grabcut"])}
        times = {k: [] for k in cases}
        for r in range(args.runs + 1):
            for name, (path, extra) in cases.items():
                env = {"PATH": "/usr/bin:/bin", "PYTHONPATH": str(path),
                       "DRACO_CACHE_DIR": str(d / "graphs")}
                t0 = time.perf_counter()
                proc = subprocess.run([sys.executable, "-m", "draco_cli", "predict", str(photo),
                                       "--model", args.model, "--out", str(d / "n.png"), *extra],
                                      cwd=d, env=env, capture_output=True, text=True)
                if proc.returncode != 0:
                    sys.exit(f"{name}: draco predict failed: {proc.stderr.strip()}")
                if r:
                    times[name].append(time.perf_counter() - t0)
    print(f"`draco predict` on a 640x480 photo, {args.runs} runs each, interleaved:")
    for name, t in times.items():
        print(f"  {name:26s} median {statistics.median(t):.3f} s ({min(t):.3f}-{max(t):.3f})")


if __name__ == "__main__":
    guard.run(main)
