"""Picture of draco render's domain randomization, stage by stage (docs/img/randomization_*.jpg).

    python benchmarks/randomization_montage.py --category car --out docs/img/randomization_car.jpg

Rows: the first generator (--randomize none), then the stages switched on one
after another (framing; + scene and light; + backgrounds; + occluders; + camera;
+ paint; + signage; + proportions = all). Columns: views of the same instances. Each stage has its own random
stream, so a row differs from the one above only by what its stage adds.
"""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import cv2
import numpy as np

from draco_cli.synth.generate import STAGES, RenderSettings, render_dataset
import guard


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--category", default="car")
    ap.add_argument("--instances", type=int, default=2)
    ap.add_argument("--views", default="0,9,17,26", help="view indices per instance")
    ap.add_argument("--seed", type=int, default=900)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    views = [int(v) for v in args.views.split(",")]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(len(STAGES) + 1):
            s = RenderSettings(args.category, args.instances, max(views) + 1, 128, 128, args.seed,
                               randomize=STAGES[:k])
            root = Path(tmp) / f"r{k}"
            render_dataset(s, root, workers=2)
            tiles = [cv2.imread(str(root / f"{args.category}_{i:05d}" / f"{v:03d}.rgb.png"))
                     for i in range(args.instances) for v in views]
            row = np.concatenate(tiles, 1)
            label = "none" if k == 0 else ("+ " + STAGES[k - 1] if k < len(STAGES) else "all")
            cv2.putText(row, label, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 2,
                        cv2.LINE_AA)
            cv2.putText(row, label, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1,
                        cv2.LINE_AA)
            rows.append(row)
    cv2.imwrite(args.out, np.concatenate(rows, 0), [cv2.IMWRITE_JPEG_QUALITY, 88])
    print(f"wrote {args.out}")


if __name__ == "__main__":
    guard.run(main)
