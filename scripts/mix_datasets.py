"""Mix the training splits of several draco-synth/1 datasets into one, by links.

    python scripts/mix_datasets.py OUT FIRST OTHER [OTHER ...] [--prefixes dr,plain]

OUT/dataset.json lists every dataset's train instances (renamed PREFIX_name,
each a symbolic link to its folder) and keeps FIRST's val and test splits,
depth scale and reference camera, so validation and evaluation read FIRST's
ground truth only. Training reads no depth, so the other datasets' depth
scale does not matter; their reference camera must equal FIRST's, because the
network predicts depth for that camera (docs/DATASET.md).
Used to train on randomized views together with the first generator's views.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np


def mix(out: Path, sources: list[Path], prefixes: list[str]) -> dict:
    metas = [json.loads((s / "dataset.json").read_text()) for s in sources]
    first = metas[0]
    for s, m in zip(sources[1:], metas[1:]):
        for key in ("format", "category", "image_size", "keypoint_names"):
            if m[key] != first[key]:
                raise SystemExit(f"{s / 'dataset.json'}: {key}: differs from {sources[0]}")
        if not np.allclose(m.get("K"), first.get("K")):
            raise SystemExit(f"{s / 'dataset.json'}: K: reference camera differs from "
                             f"{sources[0]}")
    out.mkdir(parents=True, exist_ok=False)
    splits = {"train": [], "val": [], "test": []}
    instances = []
    for src, meta, pre in zip(sources, metas, prefixes):
        keep = ("train", "val", "test") if src is sources[0] else ("train",)
        for split in keep:
            for name in meta["splits"][split]:
                new = f"{pre}_{name}"
                os.symlink(os.path.relpath((src / name).resolve(), out.resolve()), out / new)
                splits[split].append(new)
                instances.append(new)
    mixed = dict(first, instances=instances, splits=splits,
                 generator={"name": "mix_datasets.py",
                            "sources": [{"path": str(s), "prefix": p, "generator": m["generator"]}
                                        for s, p, m in zip(sources, prefixes, metas)]})
    (out / "dataset.json").write_text(json.dumps(mixed, indent=1, sort_keys=True))
    return mixed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("sources", type=Path, nargs="+")
    ap.add_argument("--prefixes", default="", help="one per source (default d0,d1,...)")
    args = ap.parse_args()
    prefixes = args.prefixes.split(",") if args.prefixes else [
        f"d{i}" for i in range(len(args.sources))]
    if len(prefixes) != len(args.sources) or len(args.sources) < 2:
        sys.exit("mix_datasets: give two or more sources and one prefix per source")
    m = mix(args.out, args.sources, prefixes)
    print(f"{args.out}: {len(m['splits']['train'])} train instances, val and test from "
          f"{args.sources[0]}")


if __name__ == "__main__":
    main()
