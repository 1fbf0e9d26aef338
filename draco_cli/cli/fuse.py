"""`draco fuse`: one point cloud from the NOCS maps of several views."""
from __future__ import annotations

import json
import sys
from functools import partial
from pathlib import Path

import typer

from ..refine import BOX_HELP, REFINE_HELP, BoxError, parse_box, resolve_refine
from .checks import (check_input_file, check_number, check_outputs, check_threads,
                     model_input)
from .common import fail, maybe_progress

HELP = ("Fuse several views into one point cloud: the set union of their NOCS points in the "
        "canonical unit cube (no registration needed), cleaned, written as a binary PLY with "
        "colours. VIEWS are photos (the model predicts their NOCS and mask, in batches), "
        "*.nocs.png maps (with sibling *.mask.png / *.rgb.png), folders or glob patterns.")
EPILOG = ("Examples:\n\n"
          "  draco fuse views/*.jpg -o car.ply\n\n"
          "  draco fuse data/car/car_00000/*.nocs.png -o car.ply\n\n"
          "  draco fuse outputs/ -o car.ply --voxel 0.005 --min-views 2 --color nocs")


def fuse(
    views: list[str] = typer.Argument(..., help="NOCS maps, folders or globs."),
    out: Path = typer.Option(..., "--out", "-o", help="Output .ply file."),
    voxel: float = typer.Option(None, "--voxel", help="Voxel size for down-sampling (NOCS "
                                                       "units; the cube is 1)."),
    color: str = typer.Option("rgb", "--color", help="rgb (from *.rgb.png) or nocs."),
    clean: bool = typer.Option(True, "--clean/--no-clean", help="Remove statistical outliers."),
    min_views: int = typer.Option(1, "--min-views", help="Keep points seen by >= K views."),
    scale: float = typer.Option(None, "--scale",
                                help="Write (p - 0.5) * SCALE (scene units) instead of the cube."),
    scale_from: Path = typer.Option(None, "--scale-from",
                                    help="Take SCALE from a pose JSON written by draco pose."),
    model: str = typer.Option("car", "--model", "-m", help="Model for photos (name or .onnx)."),
    box_text: str = typer.Option(None, "--box", help=BOX_HELP + " The same box for every photo."),
    refine: bool | None = typer.Option(None, "--refine/--no-refine", help=REFINE_HELP,
                                show_default=False),
    threads: int = typer.Option(0, "--threads", help="ONNX Runtime threads (0 = all cores)."),
    batch: int = typer.Option(8, "--batch", help="Photos per ONNX Runtime call."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
) -> None:
    from .. import files
    from ..fuse import collect_views, fuse as fuse_points, masked_points, view_points, write_ply
    from ..refine import check_inside
    from ..files import read_photo
    from ..runtime import Model, ModelError

    try:
        obj_box = parse_box(box_text) if box_text else None
        refine = resolve_refine(refine, obj_box)
    except BoxError as e:
        fail("fuse", str(e))
    if color not in ("rgb", "nocs"):
        fail("fuse", f"--color: expected rgb or nocs, got {color!r}")
    if out.suffix.lower() != ".ply":
        fail("fuse", f"{out}: the output must be a .ply file")
    if scale_from is not None:
        check_input_file("fuse", "--scale-from", scale_from)
        try:
            pose_json = files.read_json(scale_from)
        except files.DracoIOError as e:
            fail("fuse", f"--scale-from {e}")
        try:
            scale = float(pose_json["scale"])
        except (KeyError, TypeError, ValueError):
            fail("fuse", f"--scale-from {scale_from}: not a pose JSON with a numeric 'scale'")
    check_number("fuse", "--min-views", min_views, minimum=1)
    check_number("fuse", "--batch", batch, minimum=1)
    for name, value in (("--voxel", voxel),
                        ("--scale" if scale_from is None else f"--scale-from {scale_from}: "
                         "scale", scale)):
        check_number("fuse", name, value, positive=True)
    check_threads("fuse", threads)
    found = collect_views(views)
    if not found:
        fail("fuse", f"{' '.join(views)}: no NOCS maps or photos found")
    # The cloud must not replace a file this run reads (checked before reading any).
    check_outputs("fuse", [("--out", out)],
                  [p for v in found for p in (v.nocs, v.mask, v.rgb)] + [scale_from]
                  + (model_input(model) if any(v.nocs is None for v in found) else []))
    photos = [v for v in found if v.nocs is None]
    net = None
    if photos:
        try:
            net = Model(model, threads)
        except ModelError as e:
            fail("fuse", str(e))
        if not net.nocs_trained:
            fail("fuse", f"{net.path.name}: this model has no trained NOCS head (stage-1 "
                 "model); fusing photos needs the full model, or pass *.nocs.png maps")
    points, colors, skipped = [], [], []

    def add(view, pts, cols):
        if not len(pts):
            raise files.DracoIOError(f"{view.path}: no object pixels (empty mask)")
        points.append(pts)
        colors.append(cols)

    def skip(err):
        skipped.append(str(err))
        if len(found) > 1:
            print(f"draco fuse: skipped: {err}", file=sys.stderr)

    done = 0
    with maybe_progress(not quiet, "fuse", "views") as update:
        for view in found:
            if view.nocs is None:
                continue
            try:
                add(view, *view_points(view, color))
            except files.DracoIOError as e:
                skip(e)
            done += 1
            update(done, len(found))
        # Photos are read when needed and not kept (Model.predict_iter): once for the
        # box check, once by the model, once for the colours.
        for start in range(0, len(photos), batch):
            chunk = []
            for view in photos[start:start + batch]:
                try:
                    img = read_photo(view.rgb)
                    if obj_box is not None:
                        try:
                            check_inside(obj_box, img.shape[1], img.shape[0])
                        except BoxError as e:
                            raise files.DracoIOError(f"{view.rgb}: {e}") from None
                    del img
                    chunk.append(view)
                except files.DracoIOError as e:
                    skip(e)
            maps = net.predict_iter([partial(read_photo, v.rgb) for v in chunk], batch=batch,
                                    refine=refine, boxes=[obj_box] * len(chunk))
            for view, m in zip(chunk, maps):
                try:
                    add(view, *masked_points(m["nocs"], m["mask"] > 0.5,
                                             read_photo(view.rgb) if color == "rgb" else None))
                except files.DracoIOError as e:
                    skip(e)
                del m
            done += len(photos[start:start + batch])
            update(done, len(found))
    if not points:      # every view rejected: bad input
        fail("fuse", skipped[0] if len(found) == 1 else f"no usable view among {len(found)}")
    P, C, stats = fuse_points(points, colors, voxel, min_views, clean)
    if not len(P):
        fail("fuse", "no point is left after cleaning (lower --min-views?)", code=1)
    if scale is not None:
        P = (P - 0.5) * scale
    try:
        write_ply(out, P, C)     # checked writes; on failure the old file is kept
    except OSError as e:
        fail("fuse", f"{out}: cannot write ({e.strerror or e}); "
             + ("the old file is kept" if out.exists() else "nothing was written"), code=1)
    stats.update(out=str(out), skipped=len(skipped))
    if as_json:
        print(json.dumps(stats))
    else:
        print(f"{out}: {stats['points_out']} points from {stats['views']} views "
              f"({stats['points_in']} before cleaning), extent {stats.get('extent')}"
              + (f"; skipped {len(skipped)} views" if skipped else ""))
    if skipped:
        raise typer.Exit(1)
