"""Is `draco pose` on the example photos stable under the RANSAC seed and the photo's size?

    python benchmarks/pose_stability.py [--seeds 10] [--scales 1,2,4] [--photos car_a,...]
                                        [--car-model PATH] [--cli-check] [--detail]

For each example photo (draco_cli/examples/*.png; the car photos through the car
model, the airplane photos through the airplane model; intrinsics preset
draco-synth-128) the pose comes from ``pipeline.pose_from_photo`` with draco
pose's defaults (the model card's inlier distance, no refine, all threads), as
`draco pose IMAGE -K draco-synth-128 -m MODEL --seed S` computes it:

- seeds: the largest rotation angle between seed 0 and seeds 1..N-1, at each scale;
- scales: the photo upscaled 2x and 4x (cv2 bicubic, written as PNG, K rescaled by
  Intrinsics.resized: fx, fy times the factor, centres (c + 0.5) * f - 0.5, the
  pixel-centre convention of docs/CONVENTIONS.md), the angle of each seed's pose to
  the same seed's pose at 1x (median and maximum over seeds).

Prints one row per photo, then medians / maxima over photos, and which poses the
pipeline calls ambiguous. ``--detail`` prints every pose's score, inlier ratio and
alternatives; ``--cli-check`` runs the CLI itself once (car_a, seed 3, 2x) and
asserts that its JSON rotation equals the API's.
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import cv2

from draco_cli.geometry.intrinsics import load_intrinsics
from draco_cli.metrics import rotation_error_deg
from draco_cli.pipeline import load_model, pose_from_photo
import guard

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "draco_cli" / "examples"
PRESET = "draco-synth-128"


def upscaled(photo: Path, factor: int, folder: Path) -> Path:
    """The photo enlarged by ``factor`` (bicubic), as a PNG in folder."""
    if factor == 1:
        return photo
    img = cv2.imread(str(photo), cv2.IMREAD_COLOR)
    big = cv2.resize(img, (img.shape[1] * factor, img.shape[0] * factor),
                     interpolation=cv2.INTER_CUBIC)
    out = folder / f"{photo.stem}_x{factor}.png"
    cv2.imwrite(str(out), big)
    return out


def camera(path: Path):
    """The preset's K rescaled to this file's size."""
    h, w = cv2.imread(str(path), cv2.IMREAD_UNCHANGED).shape[:2]
    return load_intrinsics(PRESET).resized(w, h)


def measure(photo: Path, net, scales, seeds, folder: Path, detail: bool) -> dict:
    """{scale: [PoseRecord per seed]} for one photo."""
    out = {}
    for f in scales:
        path = upscaled(photo, f, folder)
        cam = camera(path)
        out[f] = [pose_from_photo(path, cam, model=net, seed=s) for s in seeds]
        if detail:
            for s, rec in zip(seeds, out[f]):
                p = rec.pose
                alts = ", ".join(f"{a.angle_to_best_deg:.0f} deg @ {a.score / p.score:.2f}"
                                 for a in p.alternatives)
                print(f"  {photo.stem} x{f} seed {s}: score {p.score:.4f}, inliers "
                      f"{p.inlier_ratio:.3f} of {p.n_points}, angle to seed 0 "
                      f"{rotation_error_deg(p.R, out[f][0].pose.R):.1f}, ambiguous "
                      f"{p.ambiguous}; alternatives [{alts}]", flush=True)
    return out


def cli_check(photo: Path, net_name: str, folder: Path, seed: int = 3, factor: int = 2) -> None:
    """The CLI's pose JSON for one case equals the API's."""
    path = upscaled(photo, factor, folder)
    # The CLI rescales the preset to the file's size itself.
    text = subprocess.run([sys.executable, "-m", "draco_cli", "pose", str(path), "-K", PRESET,
                           "-m", net_name, "--seed", str(seed), "--json"], check=True,
                          capture_output=True, text=True).stdout
    got = json.loads(text)
    want = pose_from_photo(path, camera(path), model=net_name, seed=seed).to_json()
    assert got == json.loads(json.dumps(want)), "the CLI's pose JSON differs from the API's"
    print(f"CLI check: draco pose {path.name} -K {PRESET} --seed {seed} gives the API's JSON")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--scales", default="1,2,4")
    ap.add_argument("--photos", default="", help="comma list of stems (default: all)")
    ap.add_argument("--car-model", default="car",
                    help="the car photos' model (name or .onnx path; e.g. an earlier model)")
    ap.add_argument("--detail", action="store_true")
    ap.add_argument("--cli-check", action="store_true")
    args = ap.parse_args()
    scales = [int(f) for f in args.scales.split(",")]
    if scales[0] != 1 or args.seeds < 2:
        ap.error("--scales must start with 1, --seeds be 2 or more")
    seeds = list(range(args.seeds))
    photos = sorted(EXAMPLES.glob("*.png"))
    if args.photos:
        photos = [p for p in photos if p.stem in args.photos.split(",")]
    nets, rows, ambiguous = {}, [], []
    cols = [f"seeds {f}x" for f in scales] + [c for f in scales[1:]
                                               for c in (f"{f}x-1x med", f"{f}x-1x max")]
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        if args.cli_check:
            cli_check(EXAMPLES / "car_a.png", "car", folder)
        print(f"{'photo':12s} " + " ".join(f"{c:>10s}" for c in cols), flush=True)
        for photo in photos:
            cls = photo.stem.split("_")[0]
            net = nets.setdefault(cls, load_model(args.car_model if cls == "car" else cls))
            recs = measure(photo, net, scales, seeds, folder, args.detail)
            row = {}
            for f in scales:
                R = [r.pose.R for r in recs[f]]
                row[f"seeds {f}x"] = max(rotation_error_deg(R[0], Ri) for Ri in R[1:])
                ambiguous += [f"{photo.stem} {f}x seed {s}" for s, r in zip(seeds, recs[f])
                              if r.pose.ambiguous]
            for f in scales[1:]:
                a = [rotation_error_deg(r1.pose.R, rf.pose.R) for r1, rf in zip(recs[1], recs[f])]
                row[f"{f}x-1x med"], row[f"{f}x-1x max"] = statistics.median(a), max(a)
            rows.append(row)
            print(f"{photo.stem:12s} " + " ".join(f"{row[c]:10.1f}" for c in cols), flush=True)
    for name, agg in (("median", statistics.median), ("max", max)):
        print(f"{name:12s} " + " ".join(f"{agg(r[c] for r in rows):10.1f}" for c in cols))
    print(f"ambiguous: {len(ambiguous)} of {len(photos) * len(scales) * len(seeds)} poses"
          + (": " + ", ".join(ambiguous) if ambiguous else ""))


if __name__ == "__main__":
    guard.run(main)
