"""`draco predict`: NOCS map, object-centric depth and mask from photos."""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
import typer

from ..refine import BOX_HELP, REFINE_HELP, parse_box, resolve_refine
from .common import fail, maybe_progress

HELP = ("Predict the NOCS map, object-centric depth and foreground mask of the object in "
        "each photo with an exported DRACO model (ONNX Runtime, CPU). Outputs have the "
        "input's size. With --out-dir every image gets <stem>.nocs.png (16-bit), "
        "<stem>.mask.png, <stem>.depth.png (16-bit, scale in <stem>.depth.json) and "
        "<stem>.rgb.png, ready for draco pose and draco fuse.")
EPILOG = ("Examples:\n\n"
          "  draco predict car.jpg --out nocs.png\n\n"
          "  draco predict views/*.jpg --out-dir out/ --model car --json\n\n"
          "  draco predict img.png --out nocs.png --depth depth.png --mask mask.png\n\n"
          "  draco predict street.jpg --out nocs.png --box 310,120,200,140")

DEPTH_SCALE = 1e-4


def predict(
    images: list[Path] = typer.Argument(..., help="Photos (PNG, JPEG, ...; 8/16-bit, gray, RGBA)."),
    out: Path = typer.Option(None, "--out", "-o", help="One image: write its NOCS map here."),
    out_dir: Path = typer.Option(None, "--out-dir", help="Write all maps of every image here."),
    model: str = typer.Option("car", "--model", "-m", help="Shipped model name or .onnx path."),
    depth_out: Path = typer.Option(None, "--depth", help="With --out: also the depth map."),
    mask_out: Path = typer.Option(None, "--mask", help="With --out: also the mask."),
    raw: bool = typer.Option(False, "--raw", help="With --out-dir: also <stem>.npz float maps."),
    intrinsics: str = typer.Option(None, "--intrinsics", "-K",
                                   help="Camera of the photos: rescales depth to it."),
    crop: str = typer.Option(None, "--crop", help="x,y,w,h: treat this part as the photo "
                                                  "(outputs have the part's size)."),
    box_text: str = typer.Option(None, "--box", help=BOX_HELP),
    refine: bool | None = typer.Option(None, "--refine/--no-refine", help=REFINE_HELP,
                                show_default=False),
    threads: int = typer.Option(0, "--threads", help="ONNX Runtime threads (0 = all cores)."),
    batch: int = typer.Option(8, "--batch", help="Images per ONNX Runtime call."),
    as_json: bool = typer.Option(False, "--json", help="Print per-image summaries as JSON."),
    quiet: bool = typer.Option(False, "--quiet", "-q"),
) -> None:
    from .. import io
    from ..camera import IntrinsicsError, load_intrinsics
    from ..refine import check_inside
    from ..runtime import Model, ModelError, read_photo
    from ..viz import nocs_to_rgb8

    if (out is None) == (out_dir is None):
        fail("predict", "give exactly one of --out (one image) or --out-dir")
    if out is not None and len(images) != 1:
        fail("predict", f"--out takes one image, got {len(images)}; use --out-dir")
    if out_dir is None and raw:
        fail("predict", "--raw needs --out-dir")
    if box_text is not None and crop is not None:
        fail("predict", "give --box (the object's box, outputs at the photo's size) or --crop "
             "(outputs at the part's size), not both")
    try:
        box = parse_box(crop, "--crop") if crop else None
        obj_box = parse_box(box_text) if box_text else None
        refine = resolve_refine(refine, obj_box)
        net = Model(model, threads)
        cam = load_intrinsics(intrinsics) if intrinsics else None
    except (ValueError, ModelError, IntrinsicsError) as e:
        fail("predict", str(e))
    if out_dir is not None:
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            fail("predict", f"{out_dir}: cannot create ({e.strerror or e})")

    failures, summaries, done = [], [], 0
    with maybe_progress(not quiet and len(images) > 1, "predict", "images") as update:
        for start in range(0, len(images), batch):
            chunk, photos, focals = [], [], []
            for path in images[start:start + batch]:
                try:
                    img = read_photo(path)
                    if box is not None:
                        x, y, w, h = box
                        if x + w > img.shape[1] or y + h > img.shape[0]:
                            raise io.DracoIOError(f"{path}: --crop {crop} lies outside the "
                                                  f"{img.shape[1]}x{img.shape[0]} image")
                        img = img[y:y + h, x:x + w]
                    if obj_box is not None:
                        check_inside(obj_box, img.shape[1], img.shape[0])
                    f = None
                    if cam is not None:
                        c = cam.for_image(img.shape[1], img.shape[0]) if box is None else \
                            cam.cropped(box[0], box[1], box[2], box[3])
                        f = c.fx
                    chunk.append(path)
                    photos.append(img)
                    focals.append(f)
                except (io.DracoIOError, IntrinsicsError) as e:
                    failures.append(str(e))
                    print(f"draco predict: skipped: {e}", file=sys.stderr)
                except ValueError as e:   # the --box does not fit this photo
                    failures.append(f"{path}: {e}")
                    print(f"draco predict: skipped: {failures[-1]}", file=sys.stderr)
            t0 = time.perf_counter()
            maps = net.predict(photos, focals, batch, refine=refine,
                               boxes=[obj_box] * len(photos)) if photos else []
            dt = (time.perf_counter() - t0) / max(len(photos), 1)
            for path, img, m in zip(chunk, photos, maps):
                mask = m["mask"] > 0.5
                depth = np.where(mask, m["depth"], 0.0)
                try:
                    if out is not None:
                        _write_single(out, depth_out, mask_out, m, mask, depth, net,
                                      nocs_to_rgb8)
                    else:
                        _write_dir(out_dir, path, img, m, mask, depth, raw, net)
                except OSError as e:
                    failures.append(f"{path}: cannot write outputs ({e.strerror or e})")
                    print(f"draco predict: {failures[-1]}", file=sys.stderr)
                    continue
                vals = depth[mask]
                summaries.append({"image": str(path), "size": [img.shape[1], img.shape[0]],
                                  "mask_area": int(mask.sum()),
                                  "depth_range": [float(vals.min()), float(vals.max())]
                                  if vals.size else None,
                                  "nocs": net.nocs_trained, "seconds": round(dt, 4),
                                  "crop": list(m["crop"]) if "crop" in m else None})
            done += len(images[start:start + batch])
            update(done, len(images))
    if as_json:
        print(json.dumps(summaries, indent=1))
    elif not quiet:
        for s in summaries:
            print(f"{s['image']}: mask {s['mask_area']} px, depth {s['depth_range']}")
    if not net.nocs_trained:
        print(f"draco predict: model {net.path.name} has no trained NOCS head (stage-1 model): "
              "wrote depth and mask only; NOCS needs the full model", file=sys.stderr)
    if failures:
        print(f"draco predict: {len(failures)} of {len(images)} images failed: "
              + "; ".join(failures), file=sys.stderr)
        raise typer.Exit(1)
    if out is not None and not net.nocs_trained:
        raise typer.Exit(1)  # the NOCS map asked for was not written


def _write_depth(path: Path, depth: np.ndarray) -> None:
    from .. import io

    io.write_png(path, io.encode_depth(depth, DEPTH_SCALE))
    io.write_json(path.with_suffix(".json"), {"depth_scale": DEPTH_SCALE,
                                              "units": "scene units (model)"})


def _write_single(out, depth_out, mask_out, m, mask, depth, net, nocs_to_rgb8) -> None:
    from .. import io

    if net.nocs_trained:
        io.write_png(out, nocs_to_rgb8(m["nocs"], mask))
    stem = out.with_name(out.name[:-len(".nocs.png")] if out.name.endswith(".nocs.png")
                         else out.stem)
    dpath = depth_out or (None if net.nocs_trained else Path(f"{stem}.depth.png"))
    mpath = mask_out or (None if net.nocs_trained else Path(f"{stem}.mask.png"))
    if dpath is not None:
        _write_depth(Path(dpath), depth)
    if mpath is not None:
        io.write_png(mpath, io.encode_mask(mask))


def _write_dir(out_dir, path, img, m, mask, depth, raw, net) -> None:
    from .. import io

    name = Path(path).stem
    stem = out_dir / (name[:-4] if name.endswith(".rgb") else name)  # X.rgb.png -> X.*
    io.write_png(Path(f"{stem}.rgb.png"), (img * 255 + 0.5).astype(np.uint8))
    io.write_png(Path(f"{stem}.mask.png"), io.encode_mask(mask))
    _write_depth(Path(f"{stem}.depth.png"), depth)
    if net.nocs_trained:
        io.write_png(Path(f"{stem}.nocs.png"), io.encode_nocs(m["nocs"], mask))
    if raw:
        import io as _io

        buf = _io.BytesIO()
        np.savez_compressed(buf, depth=m["depth"].astype(np.float32),
                            mask=m["mask"].astype(np.float32), nocs=m["nocs"].astype(np.float32))
        io.atomic_write_bytes(Path(f"{stem}.npz"), buf.getvalue())
