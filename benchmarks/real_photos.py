"""Real photos: the shipped models on a folder laid out as ../shared/realdev.

    python benchmarks/real_photos.py --data ../shared/realdev [--no-refine] [--json out.json]
        [--synth DIR ...] [--grabcut | --no-grabcut] [--flip | --no-flip]
        [--isolate | --no-isolate] [--per-car]

Per source, through the package's API with the CLI's defaults (so the figures
are those of `draco predict` / `pose` / `fuse` on the same photos):

- carvana/ (car model; 16 turntable views per car, views.csv, intrinsics
  K_768x512_fov48.json): mask IoU; `draco pose`'s azimuth: f = R[:, 2] (the
  object's front axis in the camera), azimuth = atan2(-f_x, -f_z), error = the
  wrapped difference to (view - 1) * 22.5 deg: fraction within 30 deg, flips
  (> 150 deg off), median; the step between views v and v + 1 of a car
  (predicted azimuth difference, wrapped, against 22.5 deg): median error and
  fraction within 15 deg; `draco fuse` of each car's 16 photos with the default
  cleaning: points kept / points before cleaning.
- voc/ (airplane model): mask IoU, VOC's void band (ignore/*.ignore.png = 255)
  left out.
- wild/car (car model), wild/airplane (airplane model): mask IoU.
- --synth DIR (repeatable; DRACO-Synth datasets, the model of their category,
  every --synth-every th view): mask IoU and the azimuth figures against the
  rendered camera, to see what the runtime options do on the models' own domain.

Mask IoU: prediction (probability > 0.5) against the mask, per image, mean over
images. A pose that fails (empty mask, too few pixels, degenerate RANSAC) is a
miss: never within 30 deg, not counted as a flip, an infinite error in the
median. --per-car also prints, per carvana car, a mark per view (view 1 first:
"." within 30 deg, "x" off, "F" a flip, "-" a failed pose) and its mean mask IoU:
where the flips sit (a car's rear views, light-coloured cars), and where the carvana mask
errors lie (mask_errors: above the car, on the floor, elsewhere, missed, near the
outline). Prints a Markdown table; --json writes every figure and the per-image records
(file stems only). The data's terms: see its README (never copy it
into this repository).
"""
from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

import cv2
import numpy as np

from draco_cli import files
from draco_cli.geometry.intrinsics import load_intrinsics
from draco_cli.fuse import collect_views, fuse, masked_points
from draco_cli.geometry.pose import THRESHOLD, DegenerateError, correspondences, estimate_pose
from draco_cli.files import read_photo
from draco_cli.runtime import Model
import guard

STEP = 22.5          # turntable step between consecutive carvana views, deg


def wrap(deg):
    """Angles (deg) wrapped into [-180, 180)."""
    return (np.asarray(deg, float) + 180.0) % 360.0 - 180.0


def azimuth(R: np.ndarray) -> float:
    """Azimuth (deg) of the object's front axis f = R[:, 2] in the camera: 0 when the
    front faces the camera, growing as it turns toward image-left."""
    f = R[:, 2]
    return float(np.degrees(np.arctan2(-f[0], -f[2])))


def mask_iou(pred: np.ndarray, gt: np.ndarray, valid: np.ndarray | None = None) -> float:
    """IoU of two (H, W) bool masks over the valid (H, W) pixels (all when None)."""
    if valid is not None:
        pred, gt = pred & valid, gt & valid
    union = (pred | gt).sum()
    return float((pred & gt).sum() / union) if union else 1.0


ERROR_KINDS = ("above", "floor", "fp_other", "fn", "edge")


def mask_errors(pred: np.ndarray, gt: np.ndarray, band: int = 5) -> dict:
    """Where the errors of a (H, W) bool prediction against a car's (H, W) bool mask lie,
    each a fraction of the union: false positives above the car's top row ("above": the
    wall behind the roof), in the car's bottom tenth or below ("floor": contact shadow and
    floor), elsewhere ("fp_other"); false negatives ("fn"); and the errors of any kind
    within ``band`` pixels of the true outline ("edge", overlapping the others)."""
    union = (pred | gt).sum()
    rows = np.flatnonzero(gt.any(axis=1))
    if not union or not len(rows):
        return dict.fromkeys(ERROR_KINDS, 0.0)
    y = np.arange(gt.shape[0])[:, None]
    fp, fn = pred & ~gt, gt & ~pred
    above = fp & (y < rows[0])
    floor = fp & (y >= rows[-1] - 0.1 * (rows[-1] - rows[0]))
    k = np.ones((2 * band + 1, 2 * band + 1), np.uint8)
    g8 = gt.astype(np.uint8)
    near = cv2.dilate(g8, k).astype(bool) & ~cv2.erode(g8, k).astype(bool)
    return {"above": above.sum() / union, "floor": floor.sum() / union,
            "fp_other": (fp & ~above & ~floor).sum() / union, "fn": fn.sum() / union,
            "edge": ((fp | fn) & near).sum() / union}


class Runner:
    """One model with the runtime options of the run: predict and pose as the CLI does."""

    def __init__(self, name: str, args):
        self.net = Model(name, args.threads, flip=args.flip, grabcut=args.grabcut,
                         isolate=args.isolate, refine=args.refine)
        # None: the card's choice (its min_zoom included), as the CLI without the flag.
        self.refine, self.margin, self.dy = args.refine, args.margin, args.dy

    def maps(self, photo: np.ndarray, focal: float | None) -> dict:
        """What `draco pose` / `draco predict -K` compute for one photo (H, W, 3)."""
        return self.net.predict([photo], [focal], refine=self.refine, margin=self.margin,
                                dy=self.dy)[0]

    def pose(self, maps: dict, K: np.ndarray):
        """`draco pose IMAGE -K ...` with every map predicted: the model card's RANSAC
        inlier distance, seed 0. None where the CLI would stop with an error."""
        m = maps.pose_pixels
        if not m.any():
            return None
        d = np.where(m, maps["depth"], 0.0)
        src, dst = correspondences(maps["nocs"], m, d, K)
        if len(src) < 10:
            return None
        try:
            return estimate_pose(src, dst, threshold=self.net.ransac_threshold or THRESHOLD,
                                 seed=0)
        except DegenerateError:
            return None

    def fuse_kept(self, photos: list[Path]) -> dict:
        """`draco fuse PHOTOS -o x.ply` (default cleaning, batches of 8): counts."""
        views = collect_views([str(p) for p in photos])
        pts, cols = [], []
        for b in range(0, len(views), 8):
            imgs = [read_photo(v.rgb) for v in views[b:b + 8]]
            for img, m in zip(imgs, self.net.predict(imgs, batch=8, refine=self.refine,
                                                     margin=self.margin, dy=self.dy)):
                p, c = masked_points(m["nocs"], m.foreground, img)
                if len(p):                      # the CLI skips a view with an empty mask
                    pts.append(p)
                    cols.append(c)
        if not pts:
            return {"points_in": 0, "points_out": 0, "kept": 0.0}
        _, _, stats = fuse(pts, cols)
        stats["kept"] = stats["points_out"] / stats["points_in"]
        return stats


def azimuth_figures(errors: list[float]) -> dict:
    """within 30 deg, flips, median of absolute azimuth errors (inf = failed pose)."""
    e = np.asarray(errors, float)
    finite = np.isfinite(e)
    return {"az_within_30": float(np.mean(e <= 30)), "flips": float(np.mean(finite & (e > 150))),
            "az_median": float(np.median(e)), "pose_failures": int((~finite).sum())}


def carvana(root: Path, run: Runner, fuse_cars: int) -> dict:
    rows = list(csv.DictReader(open(root / "views.csv")))
    cam = load_intrinsics(str(root / "K_768x512_fov48.json"))
    records, by_car = [], {}
    for r in rows:
        photo = read_photo(root / "images" / f"{r['stem']}.jpg")
        K = cam.for_image(photo.shape[1], photo.shape[0])
        maps = run.maps(photo, K.fx)
        gt = files.read_mask(root / "masks" / f"{r['stem']}.mask.png")
        pose = run.pose(maps, K.K)
        az = azimuth(pose.R) if pose is not None else None
        err = abs(float(wrap(az - float(r["azimuth_deg"])))) if az is not None else np.inf
        rec = {"stem": r["stem"], "car": r["car"], "view": int(r["view"]),
               "iou": mask_iou(maps.foreground, gt), "azimuth": az, "az_error": err,
               "mask_errors": mask_errors(maps.foreground, gt),
               "crop": list(maps["crop"]) if "crop" in maps else None}
        records.append(rec)
        by_car.setdefault(r["car"], {})[rec["view"]] = rec
    steps = []
    for views in by_car.values():
        for v in sorted(views):
            a, b = views[v], views.get(v + 1)
            if b is None:
                continue
            if a["azimuth"] is None or b["azimuth"] is None:
                steps.append(np.inf)
            else:
                steps.append(abs(float(wrap(wrap(b["azimuth"] - a["azimuth"]) - STEP))))
    steps = np.asarray(steps)
    fused = {}
    for car in sorted(by_car)[:fuse_cars]:
        fused[car] = run.fuse_kept([root / "images" / f"{r['stem']}.jpg"
                                    for r in sorted(by_car[car].values(),
                                                    key=lambda q: q["view"])])
    out = {"n": len(records), "mask_iou": float(np.mean([r["iou"] for r in records])),
           **azimuth_figures([r["az_error"] for r in records]),
           "step_median": float(np.median(steps)), "step_within_15": float(np.mean(steps <= 15)),
           "steps": len(steps), "fuse": fused, "records": records}
    if fused:
        kept = [f["kept"] for f in fused.values()]
        out["fuse_first_car"] = sorted(fused)[0]
        out["fuse_kept_first"] = kept[0]
        out["fuse_kept_median"] = float(np.median(kept))
    return out


def masks_only(root: Path, run: Runner, ignore: bool = False) -> dict:
    """Mask IoU over images/*, masks/<stem>.mask.png (and ignore/<stem>.ignore.png)."""
    records = []
    for path in sorted(p for p in (root / "images").iterdir() if p.is_file()):
        photo = read_photo(path)
        maps = run.maps(photo, None)
        gt = files.read_mask(root / "masks" / f"{path.stem}.mask.png")
        valid = ~files.read_mask(root / "ignore" / f"{path.stem}.ignore.png") if ignore else None
        records.append({"stem": path.stem, "iou": mask_iou(maps.foreground, gt, valid),
                        "crop": list(maps["crop"]) if "crop" in maps else None})
    return {"n": len(records), "mask_iou": float(np.mean([r["iou"] for r in records])),
            "records": records}


def synth(root: Path, runners: dict, args) -> tuple[str, dict]:
    """A DRACO-Synth dataset: mask IoU and azimuth against the rendered camera."""
    from draco_cli.dataset import load_dataset, load_instance

    info = load_dataset(root)
    run = runners[info.category]
    records = []
    for name in (info.split(args.synth_split) if args.synth_split else info.instances):
        d = load_instance(info, name, ground_truth=False)
        for v in range(0, len(d.rgb), args.synth_every):
            maps = run.maps(d.rgb[v].astype(np.float32) / 255, float(d.K[0, 0]))
            pose = run.pose(maps, d.K)
            az_true = azimuth(np.linalg.inv(d.T_world_cam[v])[:3, :3])
            err = abs(float(wrap(azimuth(pose.R) - az_true))) if pose is not None else np.inf
            records.append({"stem": f"{name}/{v:03d}", "iou": mask_iou(maps.foreground,
                                                                       d.mask[v]),
                            "az_true": az_true, "az_error": err})
    return info.category, {"n": len(records),
                           "mask_iou": float(np.mean([r["iou"] for r in records])),
                           **azimuth_figures([r["az_error"] for r in records]),
                           "records": records}


def per_car(records: list[dict]) -> str:
    """One line per carvana car: its views' azimuth marks in view order, mean mask IoU."""
    def mark(r: dict) -> str:
        e = r["az_error"]
        return "-" if e is None or not np.isfinite(e) else "F" if e > 150 else "x" if e > 30 else "."

    lines = []
    for car in sorted({r["car"] for r in records}):
        rs = sorted((r for r in records if r["car"] == car), key=lambda r: r["view"])
        lines.append(f"{car}  {' '.join(mark(r) for r in rs)}  "
                     f"mask IoU {np.mean([r['iou'] for r in rs]):.3f}")
    return "\n".join(lines)


def error_summary(records: list[dict]) -> str:
    """The carvana records' mask_errors, each averaged over the photos, as one line."""
    e = {k: 100 * np.mean([r["mask_errors"][k] for r in records]) for k in ERROR_KINDS}
    return (f"carvana mask errors, mean share of the union: false positives above the car "
            f"{e['above']:.1f} %, on the floor (bottom tenth and below) {e['floor']:.1f} %, "
            f"elsewhere {e['fp_other']:.1f} %; false negatives {e['fn']:.1f} %; within 5 px "
            f"of the outline (any kind) {e['edge']:.1f} %")


def pct(x) -> str:
    return "" if x is None else f"{100 * x:.0f} %"


def table(results: dict) -> str:
    """The Markdown table of all sources (empty cells where a figure does not apply)."""
    lines = ["| source | model | images | mask IoU | az within 30 deg | flips > 150 deg | "
             "median az error | step error (median; within 15 deg) | fuse kept |",
             "|---|---|---|---|---|---|---|---|---|"]
    for src, r in results.items():
        cells = [src, r["model"], str(r["n"]), f"{r['mask_iou']:.3f}", "", "", "", "", ""]
        if "az_median" in r:
            cells[4:7] = [pct(r["az_within_30"]), pct(r["flips"]), f"{r['az_median']:.1f} deg"]
        if "step_median" in r:
            cells[7] = f"{r['step_median']:.1f} deg; {pct(r['step_within_15'])}"
        if r.get("fuse"):
            f = r["fuse"][r["fuse_first_car"]]
            cells[8] = (f"{100 * f['kept']:.1f} % ({f['points_out']:,} of {f['points_in']:,}; "
                        f"{len(r['fuse'])} cars: median {100 * r['fuse_kept_median']:.1f} %)")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


SOURCES = {"carvana": "car", "voc": "airplane", "wild/car": "car", "wild/airplane": "airplane"}


def _zoom(refine) -> str:
    """' at zoom >= Z' for a card's refine.min_zoom (refine is True when asked for)."""
    return "" if refine is True else f" at zoom >= {refine:g}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True, help="folder laid out as ../shared/realdev")
    ap.add_argument("--car-model", default="car")
    ap.add_argument("--airplane-model", default="airplane")
    ap.add_argument("--refine", action=argparse.BooleanOptionalAction, default=None,
                    help="find the object first, as the CLI's --refine/--no-refine "
                         "(default: each model card's choice)")
    ap.add_argument("--margin", type=float, default=None,
                    help="crop margin of the second pass (default: the model's)")
    ap.add_argument("--dy", type=float, default=None,
                    help="where the box sits below the crop's centre (default: the model's)")
    ap.add_argument("--grabcut", action=argparse.BooleanOptionalAction, default=None,
                    help="snap masks to the photo, as the CLI's --grabcut/--no-grabcut "
                         "(default: each model card's choice)")
    ap.add_argument("--flip", action=argparse.BooleanOptionalAction, default=None,
                    help="mirror averaging, as the CLI's --flip/--no-flip (default: each "
                         "model card's choice)")
    ap.add_argument("--isolate", action=argparse.BooleanOptionalAction, default=None,
                    help="the mask again with the background greyed, as the CLI's "
                         "--isolate/--no-isolate (default: each model card's choice)")
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--fuse-cars", type=int, default=6,
                    help="carvana cars fused one by one (0: no fusion)")
    ap.add_argument("--synth", action="append", default=[],
                    help="also a DRACO-Synth dataset (repeatable)")
    ap.add_argument("--synth-every", type=int, default=5)
    ap.add_argument("--synth-split", default=None,
                    help="only this split's instances of each --synth dataset (default: all)")
    ap.add_argument("--json", dest="json_path", default=None, help="write all figures here")
    ap.add_argument("--per-car", action="store_true",
                    help="per carvana car: which views are off or flipped")
    ap.add_argument("--sources", default="carvana,voc,wild/car,wild/airplane",
                    help="comma list of the sources to run (default: all four)")
    args = ap.parse_args()
    wanted = args.sources.split(",")
    if not set(wanted) <= set(SOURCES):
        guard.fail(f"--sources: expected some of {', '.join(SOURCES)}")
    data = Path(args.data)
    if not (data / "carvana" / "views.csv").is_file():
        guard.fail(f"{data}: no carvana/views.csv (not a realdev folder)")
    t0 = time.perf_counter()
    runners = {"car": Runner(args.car_model, args),
               "airplane": Runner(args.airplane_model, args)}
    models = {"car": args.car_model, "airplane": args.airplane_model}
    run = {"carvana": lambda: carvana(data / "carvana", runners["car"], args.fuse_cars),
           "voc": lambda: masks_only(data / "voc", runners["airplane"], ignore=True),
           "wild/car": lambda: masks_only(data / "wild" / "car", runners["car"]),
           "wild/airplane": lambda: masks_only(data / "wild" / "airplane", runners["airplane"])}
    results = {}
    for src in wanted:
        results[src] = run[src]()
        results[src]["model"] = models[SOURCES[src]]
    for root in args.synth:
        cat, r = synth(Path(root), runners, args)
        r["model"] = models[cat]
        results[f"synth {Path(root).name}"] = r
    seconds = time.perf_counter() - t0
    # refine per category: false, true (every object found) or the card's min_zoom
    options = {"refine": {c: ((r.net.min_zoom or True) if r.net.refine else False)
                          if r.refine is None else r.refine for c, r in runners.items()},
               "grabcut": {c: r.net.grabcut for c, r in runners.items()},
               "isolate": {c: r.net.isolate for c, r in runners.items()},
               "margin": {c: r.net.margin if args.margin is None else args.margin
                          for c, r in runners.items()},
               "dy": {c: r.net.dy if args.dy is None else args.dy for c, r in runners.items()}}
    # The crop framing only matters to the second pass.
    framing = ", ".join((f"{c} refine{_zoom(options['refine'][c])}, margin "
                         f"{options['margin'][c]:g} dy {options['dy'][c]:g} "
                         if options["refine"][c] else f"{c} one pass ")
                        + f"grabcut {options['grabcut'][c] or 'off'}"
                        + (" isolate" if options["isolate"][c] else "") for c in runners)
    print(f"real photos in {data} ({framing}; {seconds:.0f} s):\n")
    print(table(results))
    if args.per_car and "carvana" in results:
        print("\n" + per_car(results["carvana"]["records"]))
        print("\n" + error_summary(results["carvana"]["records"]))
    if args.json_path:
        files.atomic_write_bytes(args.json_path, json.dumps(
            {"data": str(data), "options": options, "seconds": seconds, "sources": results},
            indent=1).encode())


if __name__ == "__main__":
    guard.run(main)
