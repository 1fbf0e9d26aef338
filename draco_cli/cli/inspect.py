"""`draco inspect`: validate a dataset, summarise it, draw a montage."""
from __future__ import annotations

import json
from pathlib import Path

import typer

from .checks import check_outputs, check_range
from .common import fail

HELP = ("Check that a folder is a valid draco-synth/1 dataset (every file and field), "
        "print a summary, and optionally draw a montage of sample views "
        "(RGB, mask, depth, NOCS, keypoints).")
EPILOG = ("Examples:\n\n"
          "  draco inspect data/car\n\n"
          "  draco inspect data/car --montage car.png --instances 4 --views 3")


def inspect(
    root: Path = typer.Argument(..., help="Dataset folder (holds dataset.json)."),
    montage: Path = typer.Option(None, "--montage", help="Write a montage PNG here."),
    instances: int = typer.Option(None, "--instances", show_default=False,
                                  help="Instances in the montage (default: 4, or all when "
                                       "fewer)."),
    views: int = typer.Option(None, "--views", show_default=False,
                              help="Views per instance in the montage (default: 3, or all "
                                   "when fewer)."),
    quick: bool = typer.Option(False, "--quick", help="Check dataset.json and cameras only."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    from ..dataset import DatasetError, check_instances, load_dataset

    check_range("inspect", "--instances", instances, 1)
    check_range("inspect", "--views", views, 1)
    if montage is not None:
        check_outputs("inspect", [("--montage", montage)], [root / "dataset.json"])
        _check_outside_dataset(root, montage)
    try:
        info = load_dataset(root)
        n_views = 0
        vis, per_instance = [], []
        for _, poses, kps in check_instances(info, quick):
            n_views += len(poses)
            per_instance.append(len(poses))
            vis.append(kps[..., 2].mean())
        summary = {"root": str(root), "format": info.meta["format"], "category": info.category,
                   "image_size": [info.width, info.height], "instances": len(info.instances),
                   "views": n_views, "splits": {k: len(v) for k, v in info.splits.items()},
                   "keypoints": len(info.keypoint_names),
                   "keypoint_visibility": round(float(sum(vis) / len(vis)), 4)}
        if montage is not None:
            _write_montage(info, montage, instances, views, per_instance)
            summary["montage"] = str(montage)
    except DatasetError as e:
        fail("inspect", str(e))
    if as_json:
        print(json.dumps(summary, indent=1))
    else:
        for k, v in summary.items():
            print(f"{k:20s} {v}")


def _write_montage(info, montage: Path, instances, views, per_instance: list[int]) -> None:
    """The --montage picture: instances x views rows of the dataset's maps."""
    from .. import files
    from ..viz import dataset_montage

    n_inst = _count("--instances", instances, 4, len(info.instances), "instances")
    n_view = _count("--views", views, 3, min(per_instance[:n_inst]), "views per instance")
    _check_montage_size(info, n_inst, n_view)
    picture = dataset_montage(info, n_inst, n_view)
    try:
        files.write_png(montage, picture)
    except OSError as e:
        fail("inspect", f"--montage {montage}: cannot write ({e.strerror or e})", code=1)


def _count(option: str, given: int | None, default: int, available: int, what: str) -> int:
    """A montage count: the default capped by what the dataset has; a given one checked."""
    if given is None:
        return min(default, available)
    if given > available:
        fail("inspect", f"{option}: the dataset has {available} {what}, got {given}")
    return given


MAX_MONTAGE_PIXELS = 64_000_000


def _check_montage_size(info, n_inst: int, n_view: int) -> None:
    """Refuse a montage larger than MAX_MONTAGE_PIXELS before drawing it (a row per
    view, five tiles of the image size across)."""
    w, h = 5 * info.width, n_inst * n_view * info.height
    if w * h > MAX_MONTAGE_PIXELS:
        fail("inspect", f"--instances {n_inst} x --views {n_view}: the montage would be "
             f"{w}x{h} ({w * h / 1e6:.0f} megapixels), more than "
             f"{MAX_MONTAGE_PIXELS / 1e6:.0f}; ask for fewer")


def _check_outside_dataset(root: Path, montage: Path) -> None:
    """Refuse a montage that would replace dataset.json or a file of an instance folder."""
    try:
        rel = montage.resolve().relative_to(root.resolve())
    except ValueError:
        return
    if len(rel.parts) > 1 or rel.name == "dataset.json":
        fail("inspect", f"--montage {montage}: lies inside the dataset {root} "
             f"({rel.parts[0]}); writing it would change the dataset, choose another path")
