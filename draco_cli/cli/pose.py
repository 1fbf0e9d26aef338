"""`draco pose`: 7-DoF pose and size of the object in a photo."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import typer

from ..refine import BOX_HELP, REFINE_HELP, parse_box, resolve_refine
from .checks import (check_number, check_outputs, check_seed, check_threads, intrinsics_input,
                     model_input)
from .common import fail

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


def find_depth_scale(depth_path: Path) -> float | None:
    """depth_scale from a draco dataset.json above the file, or a <depth>.json sidecar."""
    from .. import files

    side = depth_path.with_suffix(".json")
    for cand in (side, depth_path.parent / "dataset.json", depth_path.parent.parent /
                 "dataset.json"):
        if cand.is_file():
            try:
                scale = files.read_json(cand).get("depth_scale")
            except (files.DracoIOError, AttributeError):
                continue
            if isinstance(scale, (int, float)) and scale > 0:
                return float(scale)
    return None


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
    threads: int = typer.Option(0, "--threads", help="ONNX Runtime threads (0 = all cores)."),
    out: Path = typer.Option(None, "--out", "-o", help="Write the pose JSON here."),
    overlay: Path = typer.Option(None, "--overlay", help="Write the image with the 3D box."),
    as_json: bool = typer.Option(False, "--json", help="Print the pose JSON."),
) -> None:
    from .. import files
    from ..camera import load_intrinsics
    from ..errors import DracoError
    from ..pose import THRESHOLD, correspondences, estimate_pose, rescale
    from ..files import read_photo
    from ..runtime import Model, ModelError

    check_threads("pose", threads)
    check_seed("pose", seed)
    for name, value in (("--threshold", threshold), ("--object-size", object_size),
                        ("--depth-scale", depth_scale)):
        check_number("pose", name, value, positive=True)
    check_number("pose", "--image-id", image_id, minimum=0)
    # Outputs are checked before anything is read: neither may replace an input.
    inputs = [image, nocs, mask, depth,
              *([depth.with_suffix(".json"), depth.parent / "dataset.json",
                 depth.parent.parent / "dataset.json"] if depth else []),
              *intrinsics_input(intrinsics), *(model_input(model) if nocs is None or
                                               depth is None else [])]
    check_outputs("pose", [("--out", out), ("--overlay", overlay)], inputs)
    predicted, crop = [], None
    try:
        obj_box = parse_box(box_text) if box_text else None
        refine = resolve_refine(refine, obj_box)
        photo = read_photo(image)
        rgb = (photo * 255 + 0.5).astype(np.uint8)
        h, w = rgb.shape[:2]
        cam = load_intrinsics(intrinsics, image_id).for_image(w, h)

        def same_size(path, arr):      # checked before any map is combined with another
            if arr.shape[:2] != (h, w):
                raise files.DracoIOError(f"{path}: is {arr.shape[1]}x{arr.shape[0]}, the image "
                                      f"{image} is {w}x{h}; give maps of the photo's size")
            return arr

        # The maps given are read (and checked) before the model runs.
        n = same_size(nocs, files.read_nocs(nocs)) if nocs is not None else None
        m = same_size(mask, files.read_mask(mask)) if mask is not None else None
        d = None
        if depth is not None:
            if depth.suffix.lower() != ".npy" and depth_scale is None:
                depth_scale = find_depth_scale(depth)
                if depth_scale is None:
                    raise files.DracoIOError(f"{depth}: --depth-scale is needed for a depth PNG")
            d = same_size(depth, files.read_depth(depth, depth_scale))
        if nocs is None or depth is None:
            net = Model(model, threads)
            if nocs is None and not net.nocs_trained:
                raise ModelError(f"{net.path.name}: this model has no trained NOCS head "
                                 "(stage-1 model); pass --nocs or use the full model")
            maps = net.predict([photo], [cam.fx], refine=refine, boxes=[obj_box])[0]
            crop = maps.get("crop")
        if nocs is None:
            n = maps["nocs"]
        if mask is None:
            if nocs is None:
                m = maps["mask"] > 0.5
                predicted.append("mask")
            else:
                m = n.max(-1) > 0
        if nocs is None:
            predicted.append("nocs")
        if depth is None:
            d = np.where(m, maps["depth"], 0.0)
            predicted.append("depth")
            # Predicted depth is noisier than a sensor's: the model's own inlier distance.
            threshold = threshold or net.ransac_threshold
        if not m.any():
            raise files.DracoIOError(f"{mask or nocs or image}: the mask is empty")
        src, dst = correspondences(n, m, d, cam.K)
        if len(src) < 10:
            raise files.DracoIOError(f"{depth or image}: only {len(src)} object pixels have a valid depth")
        threshold = threshold or THRESHOLD
        result = estimate_pose(src, dst, threshold=threshold, seed=seed)
        if object_size is not None:
            result = rescale(result, object_size)
    except DracoError as e:
        fail("pose", str(e))
    record = {"image": str(image), **result.to_json(),
              "units": "object size given" if object_size else
              ("model depth (training scene units)" if "depth" in predicted else
               "depth map units"),
              "predicted": predicted, "ransac_threshold": threshold,
              "crop": list(crop) if crop is not None else None,
              "intrinsics": cam.K.tolist()}
    text = json.dumps(record, indent=1)
    # Both outputs appear together, or neither (and old files stay as they were).
    with files.Outputs() as outputs:
        try:
            if out is not None:
                outputs.write_bytes(out, (text + "\n").encode())
            if overlay is not None:
                from ..viz import draw_pose

                outputs.write_png(overlay, draw_pose(rgb, cam.K, result))
            outputs.commit()
        except OSError as e:
            fail("pose", f"{e.filename or out}: cannot write ({e.strerror or e}); no output "
                 "was written", code=1)
    if as_json:
        print(text)
    else:
        angles = np.degrees(np.arccos(np.clip((np.trace(result.R) - 1) / 2, -1, 1)))
        print(f"{image}: t = {np.round(result.t, 4).tolist()}, scale {result.s:.4f}, "
              f"size {np.round(result.size, 4).tolist()}, rotation {angles:.1f} deg from "
              f"the camera axes, inliers {result.inlier_ratio:.1%} of {result.n_points}")
