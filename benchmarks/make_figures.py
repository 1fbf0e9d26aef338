"""The pictures in the README and docs/RESULTS.md, from the shipped model.

    python benchmarks/make_figures.py [--model car] [--data data/car] [--out docs/img]
    python benchmarks/make_figures.py --cloud NAME=A.ply --cloud NAME=B.ply --out-name x.png

predict_CATEGORY.png: the package's example photos of the model's category
with the predicted NOCS, mask and depth. fused_CATEGORY.png (with --data): the
first test instance's views, predicted and fused as `draco fuse` does,
splatted from three viewpoints, beside the GT NOCS cloud of the same views.
--cloud (repeatable): instead, one row per PLY of `draco fuse`, coloured by NOCS
(e.g. clouds of real photos, whose own colours stay out of the repository).
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import draco_cli
from draco_cli import files
from draco_cli.conventions import valid_nocs
from draco_cli.files import read_photo
from draco_cli.runtime import Model
from draco_cli.viz import colorize_depth, label, nocs_to_rgb8
import guard


def splat(points: np.ndarray, colors: np.ndarray, R: np.ndarray, size: int = 220
          ) -> np.ndarray:
    """Orthographic splat of NOCS points (N, 3) in [0, 1] rotated by R about the centre;
    nearest point wins per pixel."""
    p = (points - 0.5) @ R.T
    u = ((p[:, 0] * 0.9 + 0.5) * (size - 1)).astype(int)
    v = ((-p[:, 1] * 0.9 + 0.5) * (size - 1)).astype(int)
    ok = (u >= 0) & (u < size) & (v >= 0) & (v < size)
    order = np.argsort(-p[ok, 2])                      # far first, near overwrites
    img = np.full((size, size, 3), 255, np.uint8)
    img[v[ok][order], u[ok][order]] = (np.clip(colors[ok][order], 0, 1) * 255).astype(np.uint8)
    return img


def rot_y(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


def rot_x(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])


VIEWS = [rot_x(20) @ rot_y(a) for a in (-60, 30, 150)]


def clouds(specs: list[str], max_points: int = 300_000) -> np.ndarray:
    """One row of three splats per "LABEL=path.ply", points coloured by NOCS: from the
    front left, the side and the rear right."""
    views = [rot_x(20) @ rot_y(a) for a in (-35, 90, 215)]
    import open3d as o3d

    rows = []
    for spec in specs:
        name, _, path = spec.rpartition("=")
        P = np.asarray(o3d.io.read_point_cloud(path).points)
        if len(P) > max_points:
            P = P[np.random.default_rng(0).choice(len(P), max_points, replace=False)]
        rows.append(np.concatenate([label(splat(P, P, R), name or path) for R in views], 1))
    return np.concatenate(rows, 0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="car")
    ap.add_argument("--data")
    ap.add_argument("--out", default="docs/img")
    ap.add_argument("--cloud", action="append", default=[], help="LABEL=fused.ply")
    ap.add_argument("--out-name", default="clouds.png")
    args = ap.parse_args()
    out = Path(args.out)
    if args.cloud:
        files.write_png(out / args.out_name, clouds(args.cloud))
        print(f"wrote {out / args.out_name}")
        return
    model = Model(args.model)
    category = model.card["category"]
    examples = sorted((Path(draco_cli.__file__).parent / "examples").glob(f"{category}_*.png"))
    rows = []
    for path in examples:
        img = read_photo(path)
        m = model.predict([img])[0]
        mask = m.foreground
        rgb = (img * 255 + 0.5).astype(np.uint8)
        rows.append(np.concatenate([label(rgb, path.name), label(nocs_to_rgb8(m["nocs"], mask),
                                                                 "NOCS"),
                                    label(np.repeat(mask[..., None] * 255, 3, -1).astype(
                                        np.uint8), "mask"),
                                    label(colorize_depth(m["depth"], mask), "depth")], 1))
    files.write_png(out / f"predict_{category}.png", np.concatenate(rows, 0))
    print(f"wrote {out / f'predict_{category}.png'}")
    if args.data:
        from draco_cli.dataset import load_dataset, load_instance
        from draco_cli.fuse import fuse, masked_points

        info = load_dataset(args.data)
        d = load_instance(info, info.split("test")[0])
        maps = model.predict([v.astype(np.float32) / 255 for v in d.rgb])
        pts, cols, gts = [], [], []
        for v, m in enumerate(maps):
            p, c = masked_points(m["nocs"], m.foreground, d.rgb[v] / 255.0)
            pts.append(p)
            cols.append(c)
            gts.append(d.nocs[v][d.mask[v] & valid_nocs(d.nocs[v])])
        P, C, stats = fuse(pts, cols, voxel=1 / 128)
        G = np.concatenate(gts)[::7]
        top = np.concatenate([label(splat(P, C, R), "fused prediction") for R in VIEWS], 1)
        bottom = np.concatenate([label(splat(G, G, R), "GT NOCS (colour = NOCS)")
                                 for R in VIEWS], 1)
        files.write_png(out / f"fused_{category}.png", np.concatenate([top, bottom], 0))
        print(f"wrote {out / f'fused_{category}.png'}: {stats['points_out']} points from "
              f"{len(maps)} views of {d.name}")


if __name__ == "__main__":
    guard.run(main)
