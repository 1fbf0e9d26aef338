"""How much of a model's error on the turntable photos comes from their background.

    python benchmarks/background_cues.py --data ../shared/realdev [--model car]
        [--variants as-is,grey,...] [--json out.json]

A diagnosis, not a runtime method: each variant changes the photo's background using
the ground-truth mask (which a user does not have), then measures the model as
`benchmarks/real_photos.py` does on carvana (mask IoU; `draco pose`'s azimuth within 30
deg, flips over 150 deg; flips among rear views, true azimuth within 60 deg of 180, and
among the other views). What the variants do to each photo:

- as-is: nothing;
- grey / white: every background pixel mid grey (0.5) / white (0.9), a plain studio;
- grayscale, mirror (the photo and its truth flipped left-right), blur (Gaussian, 2.5 px):
  the whole photo;
- wall-above-flat: the rows above the car's top row set to their median colour (the
  lettering over the roof gone);
- floor-grey / wall-grey: the background below / above the car's middle row grey;
- wall-flat: that wall half's background set to its median colour instead (its structure
  gone, its tone kept); wall-flat-sides / wall-flat-inside: only left and right of the
  car's columns / only within them (the wall seen above the hood and trunk);
- ring-only: grey except the car and a ring of RING px around it;
- ring-grey: only that ring grey.
"""
from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import cv2
import numpy as np

from draco_cli import files
from draco_cli.files import read_photo
from draco_cli.geometry.intrinsics import load_intrinsics
import guard
import real_photos

GREY, WHITE = 0.5, 0.9
RING = 20          # photo pixels (of 768 x 512)


def variant(name: str, photo: np.ndarray, gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The photo (H, W, 3) float changed as ``name`` says, and its truth (H, W) bool."""
    if name == "as-is":
        return photo, gt
    if name == "grayscale":
        return np.repeat(photo.mean(-1, keepdims=True), 3, -1), gt
    if name == "mirror":
        return photo[:, ::-1], gt[:, ::-1]
    if name == "blur":
        return cv2.GaussianBlur(photo, (0, 0), 2.5), gt
    bg = ~gt[..., None]
    rows = np.flatnonzero(gt.any(axis=1))
    if name in ("grey", "white"):
        return np.where(bg, GREY if name == "grey" else WHITE, photo), gt
    if name == "wall-above-flat":
        out = photo.copy()
        out[:rows[0]] = np.median(photo[:rows[0]].reshape(-1, 3), axis=0)
        return out, gt
    if name in ("ring-only", "ring-grey"):
        ring = cv2.dilate(gt.astype(np.uint8), cv2.getStructuringElement(
            cv2.MORPH_ELLIPSE, (2 * RING + 1, 2 * RING + 1))).astype(bool)[..., None] & bg
        return np.where(bg & ~ring if name == "ring-only" else ring, GREY, photo), gt
    upper = np.arange(gt.shape[0])[:, None, None] < (rows[0] + rows[-1]) // 2   # the wall half
    if name == "floor-grey":
        return np.where(bg & ~upper, GREY, photo), gt
    if name == "wall-grey":
        return np.where(bg & upper, GREY, photo), gt
    if name in ("wall-flat", "wall-flat-sides", "wall-flat-inside"):
        wall = bg & upper
        if name != "wall-flat":
            cols = np.flatnonzero(gt.any(axis=0))
            x = np.arange(gt.shape[1])[None, :, None]
            beside = (x < cols[0]) | (x > cols[-1])
            wall &= beside if name == "wall-flat-sides" else ~beside
        return np.where(wall, np.median(photo[wall[..., 0]], axis=0), photo), gt
    raise ValueError(name)


VARIANTS = ("as-is", "grey", "white", "grayscale", "mirror", "blur", "wall-above-flat",
            "floor-grey", "wall-grey", "wall-flat", "wall-flat-sides", "wall-flat-inside", "ring-only", "ring-grey")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True, help="folder laid out as ../shared/realdev")
    ap.add_argument("--model", default="car")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--json", dest="json_path", default=None)
    args = ap.parse_args()
    names = args.variants.split(",")
    if not set(names) <= set(VARIANTS):
        guard.fail(f"--variants: expected some of {', '.join(VARIANTS)}")
    root = Path(args.data) / "carvana"
    if not (root / "views.csv").is_file():
        guard.fail(f"{args.data}: no carvana/views.csv (not a realdev folder)")
    run = real_photos.Runner(args.model, argparse.Namespace(
        threads=args.threads, flip=None, grabcut=None, isolate=None, refine=False,
        margin=None, dy=None))
    cam = load_intrinsics(str(root / "K_768x512_fov48.json"))
    rec = {n: {"iou": [], "err": [], "rear": []} for n in names}
    for r in csv.DictReader(open(root / "views.csv")):
        photo = read_photo(root / "images" / f"{r['stem']}.jpg")
        K = cam.for_image(photo.shape[1], photo.shape[0])
        truth = files.read_mask(root / "masks" / f"{r['stem']}.mask.png")
        az = float(r["azimuth_deg"])
        for n in names:
            img, gt = variant(n, photo, truth)
            maps = run.maps(np.ascontiguousarray(img, np.float32), K.fx)
            pose = run.pose(maps, K.K)
            want = -az if n == "mirror" else az      # a mirrored car turns the other way
            rec[n]["err"].append(abs(float(real_photos.wrap(real_photos.azimuth(pose.R) - want)))
                                 if pose is not None else np.inf)
            rec[n]["iou"].append(real_photos.mask_iou(maps.foreground, gt))
            rec[n]["rear"].append(abs(float(real_photos.wrap(az - 180))) <= 60)
    print(f"carvana, {args.model}, {len(rec[names[0]]['iou'])} photos; the background "
          "changed with the true mask (a diagnosis):\n")
    print("| variant | mask IoU | az within 30 deg | flips > 150 deg | flips, rear views | "
          "flips, other views |\n|---|---|---|---|---|---|")
    out = {}
    for n in names:
        e, rear = np.asarray(rec[n]["err"]), np.asarray(rec[n]["rear"])
        out[n] = {"mask_iou": float(np.mean(rec[n]["iou"])), "az_within_30": float(np.mean(e <= 30)),
                  "flips": float(np.mean(e > 150)), "rear_flips": float(np.mean(e[rear] > 150)),
                  "other_flips": float(np.mean(e[~rear] > 150)), "rear_views": int(rear.sum())}
        o = out[n]
        print(f"| {n} | {o['mask_iou']:.3f} | {o['az_within_30']:.0%} | {o['flips']:.0%} | "
              f"{o['rear_flips']:.0%} of {o['rear_views']} | {o['other_flips']:.0%} of "
              f"{len(e) - o['rear_views']} |")
    if args.json_path:
        files.atomic_write_bytes(args.json_path, json.dumps(out, indent=1).encode())


if __name__ == "__main__":
    guard.run(main)
