"""`draco predict`: NOCS map, object-centric depth and mask from photos."""
from __future__ import annotations

import json
import os
import sys
from contextlib import contextmanager
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np
import typer

from ..refine import BOX_HELP, REFINE_HELP, resolve_refine
from .checks import (InputFiles, check_outputs, check_range, check_threads, intrinsics_input,
                     model_input, refuse_input, same_file)
from .common import FLIP_HELP, GRABCUT_HELP, ISOLATE_HELP, fail, maybe_progress

HELP = ("Predict the NOCS map, object-centric depth and foreground mask of the object in "
        "each photo with an exported DRACO model (ONNX Runtime, CPU). Outputs have the "
        "input's size. With --out-dir every image gets <stem>.nocs.png (16-bit), "
        "<stem>.mask.png, <stem>.depth.png (16-bit, scale in <stem>.depth.json) and "
        "<stem>.rgb.png, ready for draco pose and draco fuse. Outputs appear only when the "
        "run has written them all: a write failure (a full disk) leaves none and the old "
        "files as they were; a photo that cannot be read is skipped (exit 1). An output "
        "that is also an input, or two outputs on one path, are refused.")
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
    flip: bool | None = typer.Option(None, "--flip/--no-flip", help=FLIP_HELP,
                                     show_default=False),
    grabcut: bool | None = typer.Option(None, "--grabcut/--no-grabcut", help=GRABCUT_HELP,
                                        show_default=False),
    isolate: bool | None = typer.Option(None, "--isolate/--no-isolate", help=ISOLATE_HELP,
                                        show_default=False),
    threads: int = typer.Option(0, "--threads", help="ONNX Runtime threads (0 = all cores)."),
    batch: int = typer.Option(8, "--batch", help="Images per ONNX Runtime call."),
    as_json: bool = typer.Option(False, "--json", help="Print per-image summaries as JSON."),
    shard: str = typer.Option("0/1", "--shard",
                              help="K/N (with --out-dir): only every N-th batch of photos from "
                                   "K (0 <= K < N), one machine's share of the list; the N "
                                   "folders copied together equal one run's, byte for byte."),
    quiet: bool = typer.Option(False, "--quiet", "-q"),
) -> None:
    from ..geometry.intrinsics import load_intrinsics
    from ..errors import DracoError
    from ..pipeline import as_box, load_model

    _check_modes(images, out, out_dir, raw, depth_out, mask_out, batch, threads)
    images = _my_share(images, shard, batch, out_dir)
    if not images:
        return      # more shards than photos: this one has nothing to do
    if box_text is not None and crop is not None:
        fail("predict", "give --box (the object's box, outputs at the photo's size) or --crop "
             "(outputs at the part's size), not both")
    if out_dir is not None and out_dir.exists() and not out_dir.is_dir():
        fail("predict", f"--out-dir {out_dir}: exists and is not a folder")
    inputs = InputFiles(list(images) + model_input(model) + intrinsics_input(intrinsics))
    try:
        box = as_box(crop, "--crop")
        obj_box = as_box(box_text)
        resolve_refine(refine, obj_box)    # refused before any work
        net = load_model(model, threads, flip, grabcut, isolate)
        cam = load_intrinsics(intrinsics) if intrinsics else None
    except DracoError as e:
        fail("predict", str(e))
    if out is not None:
        check_outputs("predict", [("--out", out), ("--depth", depth_out),
                                  ("--mask", mask_out)], inputs)
        check_outputs("predict", _single_paths(out, depth_out, mask_out, net.nocs_trained),
                      inputs)
    else:
        _check_dir_outputs(out_dir, images, raw, net.nocs_trained, inputs)
    targets = _Targets(out, out_dir, depth_out, mask_out, raw)
    with _folder_made_for(out_dir):
        summaries, failures = _run(images, targets, dict(intrinsics=cam, crop=box, box=obj_box,
                                                         refine=refine, batch=batch), net, quiet)
    _report(summaries, failures, len(images), out, net, as_json, quiet)


def _check_modes(images, out, out_dir, raw, depth_out, mask_out, batch, threads) -> None:
    """The options that say which outputs are written, checked together."""
    if (out is None) == (out_dir is None):
        fail("predict", "give exactly one of --out (one image) or --out-dir")
    if out is not None and len(images) != 1:
        fail("predict", f"--out takes one image, got {len(images)}; use --out-dir")
    if out_dir is None and raw:
        fail("predict", "--raw needs --out-dir")
    if out_dir is not None and (depth_out is not None or mask_out is not None):
        fail("predict", f"{'--depth' if depth_out is not None else '--mask'} goes with --out "
             "(one image); with --out-dir every image gets <stem>.depth.png and "
             "<stem>.mask.png")
    check_range("predict", "--batch", batch, 1)
    check_threads("predict", threads)


def _my_share(images: list[Path], shard: str, batch: int, out_dir) -> list[Path]:
    """The photos of this --shard K/N: whole batches, every N-th from K."""
    from ..shard import ShardError, parse_shard, take

    try:
        part = parse_shard(shard)
    except ShardError as e:
        fail("predict", str(e))
    if part[1] == 1:
        return images
    if out_dir is None:
        fail("predict", "--shard goes with --out-dir (every photo's maps in one folder)")
    # whole batches: ONNX Runtime's sums depend on what shares a batch, so each photo
    # must meet the same neighbours as in one run for the bytes to be the same
    batches = take([images[i:i + batch] for i in range(0, len(images), batch)], part)
    return [p for b in batches for p in b]


@contextmanager
def _folder_made_for(out_dir: Path | None):
    """Create --out-dir when missing; removed again if the run leaves it empty."""
    made = False
    if out_dir is not None and not out_dir.is_dir():
        try:
            out_dir.mkdir(parents=True)
            made = True
        except OSError as e:
            fail("predict", f"{out_dir}: cannot create ({e.strerror or e})")
    try:
        yield
    finally:
        if made:
            try:
                out_dir.rmdir()       # only when this run made it and wrote nothing
            except OSError:
                pass


@dataclass
class _Targets:
    """Where the maps go: one photo's --out (with --depth, --mask) or --out-dir."""

    out: Path | None
    out_dir: Path | None
    depth: Path | None
    mask: Path | None
    raw: bool


def _single_paths(out, depth_out, mask_out, nocs_trained):
    """(label, path) of every file --out writes (the depth's .json sidecar included)."""
    stem = out.with_name(out.name[:-len(".nocs.png")] if out.name.endswith(".nocs.png")
                         else out.stem)
    dpath = depth_out or (None if nocs_trained else Path(f"{stem}.depth.png"))
    mpath = mask_out or (None if nocs_trained else Path(f"{stem}.mask.png"))
    paths = [("--out", out)] if nocs_trained else []
    dlabel = "--depth" if depth_out is not None else "the depth map"
    if dpath is not None:
        paths += [(dlabel, Path(dpath)),
                  (f"the depth scale of {dlabel}", Path(dpath).with_suffix(".json"))]
    if mpath is not None:
        paths.append(("--mask" if mask_out is not None else "the mask", Path(mpath)))
    return paths


def _dir_stem(out_dir: Path, path) -> Path:
    name = Path(path).stem
    return out_dir / (name[:-4] if name.endswith(".rgb") else name)  # X.rgb.png -> X.*


def _dir_suffixes(raw: bool, nocs_trained: bool) -> list[str]:
    return ([".rgb.png", ".mask.png", ".depth.png", ".depth.json"]
            + ([".nocs.png"] if nocs_trained else []) + ([".npz"] if raw else []))


def _check_dir_outputs(out_dir, images, raw, nocs_trained, inputs) -> None:
    """Refuse two photos that would write the same <stem>.* and outputs that are inputs."""
    stems: dict = {}
    for path in images:
        stem = _dir_stem(out_dir, path)
        key = os.path.abspath(stem)
        if key in stems:
            other = stems[key]
            why = "is given twice" if same_file(other, path) else \
                f"and {other} would both write {stem}.*"
            fail("predict", f"{path} {why}: each photo's maps need their own name in "
                 "--out-dir; rename one or predict them into separate folders")
        stems[key] = path
        if out_dir.exists():
            for suffix in _dir_suffixes(raw, nocs_trained):
                target = Path(f"{stem}{suffix}")
                src = inputs.find(target)
                if src is not None:
                    refuse_input("predict", "--out-dir", target, src)


def _run(images, targets: _Targets, options: dict, net, quiet: bool):
    """Predict and stage every output; (summaries, failures) once all are written."""
    from .. import files
    from ..pipeline import predict_maps

    failures, summaries, batches = [], [], []
    # Every output is staged beside its target and renamed only once all are written;
    # photos are read when needed and not kept (pipeline.predict_maps).
    with files.Outputs() as outputs, \
            maybe_progress(not quiet and len(images) > 1, "predict", "images") as update:
        on_read = None if targets.out_dir is None else partial(_write_rgb, outputs,
                                                                targets.out_dir)
        for pred in predict_maps(images, net, on_read=on_read, **options):
            if pred.error is not None:
                failures.append(pred.error)
                if len(images) > 1:
                    print(f"draco predict: skipped: {pred.error}", file=sys.stderr)
            else:
                summaries.append(_write_maps(outputs, pred, targets, net))
                batches.append((pred.batch, pred.seconds))
            update(len(failures) + len(summaries), len(images))
        try:
            outputs.commit()
        except OSError as e:
            fail("predict", f"{e.filename}: cannot write ({e.strerror or e})", code=1)
    _add_seconds(summaries, batches)
    return summaries, failures


def _add_seconds(summaries: list[dict], batches: list[tuple[int, float]]) -> None:
    """Each summary's "seconds": the network's time per image of its batch."""
    total: dict[int, float] = {}
    count: dict[int, int] = {}
    for b, sec in batches:
        total[b] = total.get(b, 0.0) + sec
        count[b] = count.get(b, 0) + 1
    for s, (b, _) in zip(summaries, batches):
        s["seconds"] = round(total[b] / count[b], 4)


def _write_maps(outputs, pred, targets: _Targets, net) -> dict:
    """Stage one photo's maps; its summary."""
    m = pred.maps
    mask = m.foreground
    depth = np.where(mask, m.depth, 0.0)
    if targets.out is not None:
        _write(outputs, pred.path, lambda: _write_single(outputs, targets, m, mask, depth, net))
    else:
        _write(outputs, pred.path, lambda: _write_dir(outputs, targets.out_dir, pred.path, m,
                                                      mask, depth, targets.raw, net))
    vals = depth[mask]
    return {"image": str(pred.path), "size": list(pred.size), "mask_area": int(mask.sum()),
            "depth_range": [float(vals.min()), float(vals.max())] if vals.size else None,
            "nocs": net.nocs_trained, "crop": list(m.crop) if m.crop is not None else None}


def _report(summaries, failures, n_images: int, out, net, as_json: bool, quiet: bool) -> None:
    """Print the summaries and what failed; exit 1 or 2 when something did."""
    if as_json:
        print(json.dumps(summaries, indent=1))
    elif not quiet:
        for s in summaries:
            print(f"{s['image']}: mask {s['mask_area']} px, depth {s['depth_range']}")
    if not net.nocs_trained:
        print(f"draco predict: model {net.path.name} has no trained NOCS head (stage-1 model): "
              "wrote depth and mask only; NOCS needs the full model", file=sys.stderr)
    if failures:
        # Nothing usable at all is bad input (exit 2); some photos done, exit 1.
        code = 1 if summaries else 2
        if n_images == 1:
            fail("predict", failures[0], code=code)
        print(f"draco predict: {len(failures)} of {n_images} images failed: "
              + "; ".join(failures), file=sys.stderr)
        raise typer.Exit(code)
    if out is not None and not net.nocs_trained:
        raise typer.Exit(1)  # the NOCS map asked for was not written


def _write_depth(outputs, path: Path, depth: np.ndarray) -> None:
    from .. import files

    outputs.write_png(path, files.encode_depth(depth, DEPTH_SCALE))
    outputs.write_json(path.with_suffix(".json"), {"depth_scale": DEPTH_SCALE,
                                                   "units": "scene units (model)"})


def _write_single(outputs, targets: _Targets, m, mask, depth, net) -> None:
    from .. import files
    from ..viz import nocs_to_rgb8

    for label, path in _single_paths(targets.out, targets.depth, targets.mask,
                                     net.nocs_trained):
        if label == "--out":
            outputs.write_png(path, nocs_to_rgb8(m.nocs, mask))
        elif path.suffix == ".json" and label.startswith("the depth scale"):
            continue                                   # written with its depth map
        elif label in ("--depth", "the depth map"):
            _write_depth(outputs, path, depth)
        else:
            outputs.write_png(path, files.encode_mask(mask))


def _write_rgb(outputs, out_dir: Path, path: Path, img: np.ndarray) -> None:
    """<stem>.rgb.png of a photo as it is read (the photo is not kept)."""
    _write(outputs, path, lambda: outputs.write_png(Path(f"{_dir_stem(out_dir, path)}.rgb.png"),
                                                    _rgb8(img)))


def _rgb8(img: np.ndarray) -> np.ndarray:
    """uint8 RGB of a float photo in [0, 1] (rounded), a band of rows at a time."""
    out = np.empty(img.shape, np.uint8)
    for y in range(0, img.shape[0], 256):
        out[y:y + 256] = img[y:y + 256] * 255 + 0.5
    return out


def _write(outputs, path, write) -> None:
    """Run one staging write; a failure (a full disk) ends the run in one line."""
    try:
        write()
    except OSError as e:
        fail("predict", f"{e.filename or path}: cannot write ({e.strerror or e}); no output "
             "of this run was kept", code=1)


def _write_dir(outputs, out_dir, path, m, mask, depth, raw, net) -> None:
    """The maps of one photo into --out-dir (its <stem>.rgb.png is written when read)."""
    from .. import files

    stem = _dir_stem(out_dir, path)
    outputs.write_png(Path(f"{stem}.mask.png"), files.encode_mask(mask))
    _write_depth(outputs, Path(f"{stem}.depth.png"), depth)
    if net.nocs_trained:
        outputs.write_png(Path(f"{stem}.nocs.png"), files.encode_nocs(m["nocs"], mask))
    if raw:
        from io import BytesIO    # the standard library's

        buf = BytesIO()
        np.savez_compressed(buf, depth=m["depth"].astype(np.float32),
                            mask=m["mask"].astype(np.float32), nocs=m["nocs"].astype(np.float32))
        outputs.write_bytes(Path(f"{stem}.npz"), buf.getvalue())
