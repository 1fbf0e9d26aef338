"""`draco inspect`: validate a dataset, summarise it, draw a montage."""
from __future__ import annotations

import json
from pathlib import Path

import typer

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
    instances: int = typer.Option(4, "--instances", help="Instances in the montage."),
    views: int = typer.Option(3, "--views", help="Views per instance in the montage."),
    quick: bool = typer.Option(False, "--quick", help="Check dataset.json and cameras only."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    from ..dataset import DatasetError, load_cameras, load_dataset, load_instance

    try:
        info = load_dataset(root)
        n_views = 0
        vis = []
        for name in info.instances:
            if quick:
                _, poses, kps = load_cameras(info, name)
            else:
                data = load_instance(info, name)
                poses, kps = data.T_world_cam, data.keypoints
            n_views += len(poses)
            vis.append(kps[..., 2].mean())
        summary = {"root": str(root), "format": info.meta["format"], "category": info.category,
                   "image_size": [info.width, info.height], "instances": len(info.instances),
                   "views": n_views, "splits": {k: len(v) for k, v in info.splits.items()},
                   "keypoints": len(info.keypoint_names),
                   "keypoint_visibility": round(float(sum(vis) / len(vis)), 4)}
        if montage is not None:
            from .. import io
            from ..viz import dataset_montage

            io.write_png(montage, dataset_montage(info, instances, views))
            summary["montage"] = str(montage)
    except DatasetError as e:
        fail("inspect", str(e))
    if as_json:
        print(json.dumps(summary, indent=1))
    else:
        for k, v in summary.items():
            print(f"{k:20s} {v}")
