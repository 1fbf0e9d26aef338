"""`draco pose`: 7-DoF pose and size of the object in a photo."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import typer

from ..refine import BOX_HELP, REFINE_HELP
from .checks import (check_number, check_outputs, check_seed, check_threads, intrinsics_input,
                     model_input)
from .common import FLIP_HELP, GRABCUT_HELP, ISOLATE_HELP, fail

HELP = ("Estimate the object's 7-DoF pose (rotation, translation, scale) and size from its "
        "NOCS map, mask and depth (Umeyama inside RANSAC), and write the pose JSON and an "
        "overlay with the 3D box. Maps not given are predicted from the photo by the model "
        "(depth rescaled to your intrinsics); with a measured depth map (RGB-D) the pose is "
        "metric. --out and --overlay are written together or not at all; an output that is "
        "also an input is refused.")
EPILOG = ("Examples:\n\n"
          "  draco pose img.jpg --intrinsics K.json --overlay box.png\n\n"
          "  draco pose view.rgb.png --intrinsics K.json --nocs view.nocs.png "
          "--mask view.mask.png --depth view.depth.png --depth-scale 0.0001 --json\n\n"
          "  draco pose img.png --intrinsics nocs-real --nocs n.png --depth d.npy "
          "--out pose.json --overlay pose.png")


def pose(
    image: Path = typer.Argument(..., help="The photo (for the overlay and the image size)."),
    intrinsics: str = typer.Option(..., "--intrinsics", "-K",
                                   help="Intrinsics file (JSON/YAML, many layouts) or preset."),
    nocs: Path = typer.Option(None, "--nocs", help="NOCS map (8- or 16-bit PNG)."),
    mask: Path = typer.Option(None, "--mask", help="Object mask PNG (default: NOCS > 0)."),
    depth: Path = typer.Option(None, "--depth", help="Depth map: 16-bit PNG or .npy."),
    depth_scale: float = typer.Option(None, "--depth-scale",
                                      help="Depth PNG units per step (found in a draco "
                                           "dataset.json when omitted)."),
    object_size: float = typer.Option(None, "--object-size",
                                      help="Known diagonal of the object's box: fixes scale."),
    image_id: int = typer.Option(None, "--image-id", help="Entry of a BOP scene_camera.json."),
    threshold: float = typer.Option(None, "--threshold",
                                    help="RANSAC inlier distance, fraction of the object size "
                                         "(default: the model card's for predicted depth, else "
                                         "0.03)."),
    seed: int = typer.Option(0, "--seed", help="RANSAC seed."),
    model: str = typer.Option("car", "--model", "-m",
                              help="Model for the maps not given (name or .onnx path)."),
    box_text: str = typer.Option(None, "--box", help=BOX_HELP),
    refine: bool | None = typer.Option(None, "--refine/--no-refine", help=REFINE_HELP,
                                show_default=False),
    flip: bool | None = typer.Option(None, "--flip/--no-flip", help=FLIP_HELP,
                                     show_default=False),
    grabcut: bool | None = typer.Option(None, "--grabcut/--no-grabcut", help=GRABCUT_HELP,
                                        show_default=False),
    isolate: bool | None = typer.Option(None, "--isolate/--no-isolate", help=ISOLATE_HELP,
                                        show_default=False),
    threads: int = typer.Option(0, "--threads", help="ONNX Runtime threads (0 = all cores)."),
    out: Path = typer.Option(None, "--out", "-o", help="Write the pose JSON here."),
    overlay: Path = typer.Option(None, "--overlay", help="Write the image with the 3D box."),
    as_json: bool = typer.Option(False, "--json", help="Print the pose JSON."),
) -> None:
    from ..errors import DracoError
    from ..pipeline import depth_scale_files, pose_from_photo

    check_threads("pose", threads)
    check_seed("pose", seed)
    for name, value in (("--threshold", threshold), ("--object-size", object_size),
                        ("--depth-scale", depth_scale)):
        check_number("pose", name, value, positive=True)
    check_number("pose", "--image-id", image_id, minimum=0)
    # Outputs are checked before anything is read: neither may replace an input.
    inputs = [image, nocs, mask, depth, *(depth_scale_files(depth) if depth else []),
              *intrinsics_input(intrinsics), *(model_input(model) if nocs is None or
                                               depth is None else [])]
    check_outputs("pose", [("--out", out), ("--overlay", overlay)], inputs)
    try:
        record = pose_from_photo(image, intrinsics, nocs=nocs, mask=mask, depth=depth,
                                 depth_scale=depth_scale, object_size=object_size,
                                 image_id=image_id, threshold=threshold, seed=seed, model=model,
                                 box=box_text, refine=refine, threads=threads, flip=flip,
                                 grabcut=grabcut, isolate=isolate)
    except DracoError as e:
        fail("pose", str(e))
    text = json.dumps(record.to_json(), indent=1)
    _write_outputs(record, text, out, overlay)
    print(text if as_json else _summary(record))


def _write_outputs(record, text: str, out: Path | None, overlay: Path | None) -> None:
    """The pose JSON and the overlay: both appear together, or neither (old files kept)."""
    from .. import files
    from ..pipeline import pose_overlay

    with files.Outputs() as outputs:
        try:
            if out is not None:
                outputs.write_bytes(out, (text + "\n").encode())
            if overlay is not None:
                outputs.write_png(overlay, pose_overlay(record))
            outputs.commit()
        except OSError as e:
            fail("pose", f"{e.filename or out}: cannot write ({e.strerror or e}); no output "
                 "was written", code=1)


def _summary(record) -> str:
    """One line: translation, scale, size, rotation angle and inliers (and the rival
    pose when the pose is ambiguous)."""
    from ..geometry.pose import AMBIGUOUS_DEG

    p = record.pose
    angle = np.degrees(np.arccos(np.clip((np.trace(p.R) - 1) / 2, -1, 1)))
    text = (f"{record.image}: t = {np.round(p.t, 4).tolist()}, scale {p.s:.4f}, "
            f"size {np.round(p.size, 4).tolist()}, rotation {angle:.1f} deg from "
            f"the camera axes, inliers {p.inlier_ratio:.1%} of {p.n_points}")
    if p.ambiguous:
        rival = max((a for a in p.alternatives if a.angle_to_best_deg > AMBIGUOUS_DEG),
                    key=lambda a: a.score)
        text += (f"; ambiguous: a pose {rival.angle_to_best_deg:.0f} deg away scores "
                 f"{rival.score / p.score:.2f} of this one (the JSON's alternatives)")
    return text
