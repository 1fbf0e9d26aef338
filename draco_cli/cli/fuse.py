"""`draco fuse`: one point cloud from the NOCS maps of several views."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import typer

from ..refine import BOX_HELP, REFINE_HELP, resolve_refine
from .checks import (check_input_file, check_number, check_outputs, check_threads,
                     model_input)
from .common import FLIP_HELP, GRABCUT_HELP, ISOLATE_HELP, fail, maybe_progress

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
    flip: bool | None = typer.Option(None, "--flip/--no-flip", help=FLIP_HELP,
                                     show_default=False),
    grabcut: bool | None = typer.Option(None, "--grabcut/--no-grabcut", help=GRABCUT_HELP,
                                        show_default=False),
    isolate: bool | None = typer.Option(None, "--isolate/--no-isolate", help=ISOLATE_HELP,
                                        show_default=False),
    threads: int = typer.Option(0, "--threads", help="ONNX Runtime threads (0 = all cores)."),
    batch: int = typer.Option(8, "--batch", help="Photos per ONNX Runtime call."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
) -> None:
    from ..errors import DracoError
    from ..fuse import collect_views
    from ..pipeline import as_box, fuse_views

    try:
        obj_box = as_box(box_text)
        resolve_refine(refine, obj_box)    # refused before any work
    except DracoError as e:
        fail("fuse", str(e))
    _check_color_and_out(color, out)
    scale = _scale_from(scale_from) if scale_from is not None else scale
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

    def skipped(err: str) -> None:
        if len(found) > 1:
            print(f"draco fuse: skipped: {err}", file=sys.stderr)

    try:
        with maybe_progress(not quiet, "fuse", "views") as update:
            cloud = fuse_views(found, model, color=color, voxel=voxel, min_views=min_views,
                               clean=clean, scale=scale, box=obj_box, refine=refine,
                               batch=batch, threads=threads, flip=flip, grabcut=grabcut,
                               isolate=isolate,
                               on_skip=skipped, progress=update)
    except DracoError as e:
        fail("fuse", str(e))
    _write_cloud(cloud, out, as_json)


def _check_color_and_out(color: str, out: Path) -> None:
    if color not in ("rgb", "nocs"):
        fail("fuse", f"--color: expected rgb or nocs, got {color!r}")
    if out.suffix.lower() != ".ply":
        fail("fuse", f"{out}: the output must be a .ply file")


def _scale_from(path: Path) -> float:
    """The scale of a pose JSON written by draco pose (--scale-from)."""
    from .. import files

    check_input_file("fuse", "--scale-from", path)
    try:
        pose_json = files.read_json(path)
    except files.DracoIOError as e:
        fail("fuse", f"--scale-from {e}")
    try:
        return float(pose_json["scale"])
    except (KeyError, TypeError, ValueError):
        fail("fuse", f"--scale-from {path}: not a pose JSON with a numeric 'scale'")


def _write_cloud(cloud, out: Path, as_json: bool) -> None:
    """Write the PLY and print the summary; exit 1 when a view was skipped."""
    from ..fuse import write_ply

    if not len(cloud.points):
        fail("fuse", "no point is left after cleaning (lower --min-views?)", code=1)
    try:
        write_ply(out, cloud.points, cloud.colors)  # checked writes; on failure the old is kept
    except OSError as e:
        fail("fuse", f"{out}: cannot write ({e.strerror or e}); "
             + ("the old file is kept" if out.exists() else "nothing was written"), code=1)
    stats = dict(cloud.stats, out=str(out), skipped=len(cloud.skipped))
    if as_json:
        print(json.dumps(stats))
    else:
        print(f"{out}: {stats['points_out']} points from {stats['views']} views "
              f"({stats['points_in']} before cleaning), extent {stats.get('extent')}"
              + (f"; skipped {len(cloud.skipped)} views" if cloud.skipped else ""))
    if cloud.skipped:
        raise typer.Exit(1)
