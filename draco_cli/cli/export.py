"""`draco export`: a training checkpoint -> ONNX model + model card."""
from __future__ import annotations

import json
import math
import tempfile
from pathlib import Path

import typer

from .checks import check_checkpoint, check_number, check_outputs
from .common import fail
from ..conventions import GRABCUT_SIDE as SIDE

HELP = ("Export a training checkpoint to one ONNX graph (image -> depth, mask, nocs; dynamic "
        "batch, opset 17), rewritten to run well on ONNX Runtime's CPU provider, with its "
        "model card beside it, after checking ONNX Runtime against PyTorch on the same "
        "inputs. --int8 quantizes its convolutions (static INT8, calibrated on --calib-data's "
        "val images); CHECKPOINT may then also be an exported float model (.onnx + card). "
        "An exported model given without --int8 keeps its graph, byte for byte, and gets its "
        "card's --flip, --grabcut, --isolate, --refine, --metrics and --ransac-threshold "
        "changed (in place when -o is itself).")
EPILOG = ("Examples:\n\n  draco export runs/car-stage1/checkpoint.pt -o models/car.onnx\n\n"
          "  draco export models/car.onnx -o car-int8.onnx --int8 --calib-data data/car")


def _finite(x):
    """NaN -> None, so the card stays standard JSON (NaN is a JavaScript extension)."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_finite(v) for v in x]
    return None if isinstance(x, float) and math.isnan(x) else x


def _card_metrics(path: Path, graph_sha256: str) -> dict:
    """The card's metrics from a JSON file; an evaluate report must be of this very graph."""
    from .. import files

    try:
        m = files.read_json(path)
    except files.DracoIOError as e:
        fail("export", str(e))
    if "summary" in m:                  # the metrics.json of `draco evaluate`
        if m.get("sha256") != graph_sha256:
            fail("export", f"{path}: measured on another graph (sha256 {m.get('sha256')}, "
                           f"this export {graph_sha256})")
        m = {"evaluate": {"split": m["split"], "align_split": m["align_split"],
                          "every": m["every"], "views": m["summary"]["model"]["views"],
                          **m["summary"]}}
    return _finite(m)


def export(
    checkpoint: Path = typer.Argument(..., help="checkpoint.pt of a draco train run (with "
                                      "--int8 also an exported float model.onnx)."),
    out: Path = typer.Option(..., "--out", "-o", help="Output .onnx path."),
    metrics: Path = typer.Option(None, "--metrics",
                                 help="JSON of measured metrics for the card, or the "
                                      "metrics.json of `draco evaluate` on this graph."),
    frame_data: Path = typer.Option(None, "--frame-data",
                                    help="Dataset whose val split picks the documented NOCS "
                                         "frame (+y up, +z front); folded into the graph."),
    calibrate_mask: bool = typer.Option(
        True, "--calibrate-mask/--no-calibrate-mask",
        help="Fold log(training foreground fraction) into the mask logits (needs the run's "
             "dataset), so that 0.5 thresholds calibrated probabilities."),
    ransac_threshold: float = typer.Option(
        None, "--ransac-threshold", help="RANSAC inlier distance (fraction of the object size) "
        "for this model's predicted depth, chosen on val (benchmarks/ransac_threshold.py); "
        "recorded in the card for draco pose / evaluate."),
    int8: bool = typer.Option(False, "--int8", help="Quantize the convolutions to INT8 "
                              "(static, QDQ, per-channel weights; instance norm, ELU and the "
                              "first and output convolutions stay float); needs --calib-data."),
    calib_data: Path = typer.Option(None, "--calib-data", help="Dataset whose val split "
                                    "(every 10th view) calibrates --int8's activation ranges."),
    flip: bool | None = typer.Option(None, "--flip/--no-flip", show_default=False,
                                     help="Record in the card whether draco averages the maps "
                                          "with the mirrored photo's by default (chosen on "
                                          "val; needs the documented frame)."),
    grabcut: str = typer.Option(None, "--grabcut", show_default=False,
                                metavar="LO,HI[,relative][,window[=large]][,max_side=N]"
                                        "[,fill[=large]][,large_band=LO/HI][,large_rounds=N]"
                                        "|off",
                                help="Record in the card whether draco snaps the mask to the "
                                     "photo with GrabCut by default, and its seed band: mask "
                                     "probabilities below LO are fixed background, above HI "
                                     "fixed object (chosen on val), or off. ',relative' reads "
                                     "the band as fractions of each photo's highest "
                                     "probability; ',max_side=N' cuts a photo larger than "
                                     f"{SIDE} px at its own size up to N px; ',window' cuts "
                                     "only around the pixels not fixed as background "
                                     "(',window=large': only photos cut above "
                                     f"{SIDE} px); ',fill' takes the cut's holes into the "
                                     "object (',fill=large': as window); ',large_band' and "
                                     "',large_rounds' replace the band and GrabCut's rounds "
                                     f"for photos cut above {SIDE} px. Chosen on val."),
    isolate: bool | None = typer.Option(None, "--isolate/--no-isolate", show_default=False,
                                        help="Record in the card whether draco predicts the "
                                             "mask again with the background greyed by "
                                             "default (chosen on val)."),
    refine: bool | None = typer.Option(None, "--refine/--no-refine", show_default=False,
                                       help="Record in the card whether draco finds the "
                                            "object first (a second pass on the crop around "
                                            "the first pass's mask) by default (chosen on "
                                            "val)."),
    refine_min_zoom: float = typer.Option(
        None, "--refine-min-zoom", show_default=False,
        help="Record in the card the least zoom (the photo's longer side over the crop's) "
             "at which a found object gets the second pass; objects already framed as in "
             "training keep the first (chosen on val; 0: always)."),
    depth_data: Path = typer.Option(None, "--depth-calibration", metavar="DATA",
                                    help="Dataset whose val split (or "
                                         "--depth-calibration-split's; instances the model "
                                         "never saw) fits the depth scale that makes each "
                                         "object's posed centre agree across its views "
                                         "(camera poses only); recorded in the card, applied "
                                         "to depth."),
    depth_split: str = typer.Option(None, "--depth-calibration-split", metavar="SPLIT",
                                    show_default=False,
                                    help="The split of --depth-calibration's dataset it is "
                                         "fitted on: val, or train (a dataset rendered for "
                                         "the fit alone: more instances, a steadier "
                                         "scale); val if not given."),
) -> None:
    from_onnx = checkpoint.suffix.lower() == ".onnx"
    band = _grabcut_band(grabcut)
    test_time = {"flip": flip, "grabcut": band, "isolate": isolate, "refine": refine,
                 "refine_min_zoom": refine_min_zoom}
    _check_options(checkpoint, out, from_onnx, int8, calib_data, frame_data, ransac_threshold,
                   test_time, metrics, depth_data, depth_split)
    depth = None if depth_data is None else (depth_data, depth_split or "val")
    if from_onnx and not int8:
        _recard(checkpoint, out, metrics, ransac_threshold, test_time, depth)
        return
    if from_onnx:
        _requantize(checkpoint, out, calib_data, metrics, ransac_threshold, test_time)
        return
    net, state, ds = _load(checkpoint, out, metrics, calib_data if int8 else None)
    size = tuple(ds.get("image_size", (128, 128)))
    offset = _mask_offset(checkpoint, ds, state) if calibrate_mask else 0.0
    frame = _frame(checkpoint, net, state, frame_data) if frame_data is not None else None
    target = out.with_name(f".{out.stem}.float.onnx") if int8 else out
    if flip and frame is None:
        fail("export", "--flip: needs --frame-data (mirroring needs the documented frame)")
    diff, card = _write_float(net, state, ds, target, size, frame, offset,
                              None if int8 else metrics, ransac_threshold, test_time)
    if depth is not None:
        try:
            fitted = _depth_calibration(out, json.loads(card.read_text()), *depth)
        except typer.Exit:
            out.unlink(missing_ok=True)      # nothing half-written
            card.unlink(missing_ok=True)
            raise
        _write_card(card, fitted)
    if int8:
        try:
            _quantize(target, json.loads(card.read_text()), out, calib_data, metrics, None)
        finally:
            target.unlink(missing_ok=True)
            card.unlink(missing_ok=True)
        return
    print(f"{out}: exported ({out.stat().st_size / 2**20:.1f} MiB), card {card}, "
          f"parity {max(diff.values()):.2e}")


def _grabcut_band(text: str | None) -> dict | bool | None:
    """--grabcut: None (not given), False ("off") or {"sure_bg": LO, "sure_fg": HI}, and
    after LO,HI in any order: ',relative' ("relative": true), ',window' ("window": true),
    ',window=large' ("window": "large"), ',max_side=N' ("max_side": N), ',fill[=large]'
    ("fill_holes": true or "large"), ',large_band=LO/HI' and ',large_rounds=N' ("large":
    {"sure_bg", "sure_fg", "iterations"}: for photos cut above SIDE px only). The values
    are checked as a card's are when it loads (runtime.grabcut_problem)."""
    from ..runtime import grabcut_problem

    if text is None:
        return None
    if text.strip().lower() == "off":
        return False
    parts = [v.strip().lower() for v in text.split(",")]
    extra: dict = {}
    large: dict = {}
    flags = {"relative": ("",), "window": ("", "large"), "fill": ("", "large")}
    seen: set = set()
    try:
        for part in parts[2:]:
            key, _, value = part.partition("=")
            if key in seen:
                raise ValueError(text)
            seen.add(key)
            if key == "max_side":
                extra[key] = int(value)
            elif key == "large_band":
                large["sure_bg"], large["sure_fg"] = (float(v) for v in value.split("/"))
            elif key == "large_rounds":
                large["iterations"] = int(value)
            elif value in flags.get(key, ()):
                extra["fill_holes" if key == "fill" else key] = value or True
            else:
                raise ValueError(text)
        section = {"sure_bg": float(parts[0]), "sure_fg": float(parts[1]), **extra,
                   **({"large": large} if large else {})}
    except (ValueError, IndexError):
        fail("export", f"--grabcut {text!r}: give LO,HI (two probabilities, then optionally "
             f"',relative', ',window[=large]', ',max_side=N' (N >= {SIDE}), ',fill[=large]', "
             "',large_band=LO/HI' and ',large_rounds=N') or off")
    problem = grabcut_problem(section)
    if problem:
        fail("export", f"--grabcut {text!r}: {problem}")
    return section


def _check_options(checkpoint: Path, out: Path, from_onnx: bool, int8: bool, calib_data,
                   frame_data, ransac_threshold, test_time: dict, metrics, depth_data,
                   depth_split=None) -> None:
    """The option combinations and the packages an export needs (one line, exit 2)."""
    import importlib.util

    if depth_split is not None and depth_data is None:
        fail("export", "--depth-calibration-split: only used with --depth-calibration DATA")
    if depth_split not in (None, "val", "train"):
        fail("export", f"--depth-calibration-split {depth_split}: give val or train (the test "
             "split is never fitted on)")
    if calib_data is not None and not int8:
        fail("export", "--calib-data: only used with --int8")
    check_number("export", "--refine-min-zoom", test_time["refine_min_zoom"], minimum=0)
    if int8 and calib_data is None:
        fail("export", "--int8: needs --calib-data DIR, a dataset whose val split calibrates "
             "the activation ranges")
    if (from_onnx and not int8 and all(v is None for v in test_time.values())
            and metrics is None and ransac_threshold is None and depth_data is None):
        fail("export", f"{checkpoint}: an exported model is exported again with --int8, or "
             "with --flip / --grabcut / --isolate / --refine / --refine-min-zoom / --metrics / "
             "--ransac-threshold / --depth-calibration for its card; or give the checkpoint.pt "
             "of a draco train run")
    if int8 and depth_data is not None:
        fail("export", "--depth-calibration: fit it on the float model; --int8 carries its "
             "card's calibration over")
    if from_onnx and frame_data is not None:
        fail("export", f"--frame-data: {checkpoint} has its NOCS frame folded in already")
    if not from_onnx and importlib.util.find_spec("torch") is None:
        fail("export", "exporting needs PyTorch: pip install 'draco[train]'")
    if importlib.util.find_spec("onnx") is None:
        fail("export", "exporting needs the onnx package: pip install 'draco[train]'")
    if ransac_threshold is not None and not 0 < ransac_threshold < 1:
        fail("export", "--ransac-threshold: must be in (0, 1)")
    if out.suffix.lower() != ".onnx":
        fail("export", f"--out {out}: the model must be an .onnx file (its card is written "
             "beside it as .json)")


def _load(checkpoint: Path, out: Path, metrics, calib_data):
    """(network, checkpoint state, the run's dataset record) after checking the files."""
    from ..train.export import load_checkpoint

    check_outputs("export", [("--out", out), ("the model card", out.with_suffix(".json"))],
                  [checkpoint, metrics, checkpoint.parent / "config.json"])
    check_checkpoint("export", "checkpoint", checkpoint, ("model", "net"),
                     "a checkpoint.pt of a draco train run")
    if calib_data is not None:
        _check_calib_data(calib_data)
    try:
        net, state = load_checkpoint(checkpoint)
    except (TypeError, KeyError, RuntimeError) as e:   # another network's weights
        fail("export", f"{checkpoint}: its weights do not fit draco's network "
             f"({str(e).splitlines()[0][:200]})")
    run = checkpoint.parent
    cfg = json.loads((run / "config.json").read_text()) if (run / "config.json").is_file() else {}
    return net, state, cfg.get("dataset", {})


def _write_float(net, state, ds: dict, target: Path, size, frame, offset: float, metrics,
                 ransac_threshold, test_time: dict):
    """The float graph at target and its card: (parity per output, the card's path)."""
    import numpy as np

    from ..files import sha256
    from ..train.export import write_card
    from ..train.ortgraph import STRIDE, applied

    fold = (np.array(frame["A"]), np.array(frame["b"])) if frame is not None else None
    diff = _export_checked(net, target, size, fold, offset)
    root = Path(ds.get("root", ""))
    K = json.loads((root / "dataset.json").read_text()).get("K") \
        if (root / "dataset.json").is_file() else None
    measured = _card_metrics(metrics, sha256(target)) if metrics else None
    passes = applied(size)
    graph = {"optimized_for": "ONNX Runtime, CPU", "passes": passes,
             "input_multiple": STRIDE if "resize" in passes else 1}
    card = write_card(target, net, state, measured,
                      category=ds.get("category"), input_size=list(size), intrinsics=K,
                      parity_max_abs=diff, dataset=ds, frame=frame, mask_offset=offset,
                      pose={"ransac_threshold": ransac_threshold} if ransac_threshold else {},
                      graph=graph, **_test_time(test_time))
    return diff, card


def _test_time(options: dict, card: dict | None = None) -> dict:
    """The card's test_time section with the options given (not None) applied: flip
    (bool), grabcut (False or its band), isolate, refine (bool); empty when none says
    anything. refine_min_zoom goes to the card's refine section (the crop's framing)."""
    options = dict(options)
    zoom = options.pop("refine_min_zoom", None)
    section = dict((card or {}).get("test_time") or {})
    section.update({k: v for k, v in options.items() if v is not None})
    out = {"test_time": section} if section else {}
    if zoom is not None:
        out["refine"] = dict((card or {}).get("refine") or {}, min_zoom=zoom)
    return out


def _recard(model: Path, out: Path, metrics, ransac_threshold, test_time: dict,
            depth: tuple[Path, str] | None) -> None:
    """An exported model's card changed (--flip, --grabcut, --isolate, --refine, --metrics,
    --ransac-threshold, --depth-calibration); its graph bytes copied to --out unchanged (or
    left in place when --out is the model)."""
    from .. import files
    from ..errors import DracoError
    from ..runtime import Model

    in_place = out.resolve() == model.resolve()
    if not in_place:
        check_outputs("export", [("--out", out), ("the model card", out.with_suffix(".json"))],
                      [model, model.with_suffix(".json"), metrics])
    try:
        net = Model(str(model), threads=1, flip=True if test_time["flip"] else None)
    except DracoError as e:
        fail("export", str(e))
    card = dict(net.card, file=out.name, **_test_time(test_time, net.card))
    if ransac_threshold is not None:
        card["pose"] = dict(card.get("pose") or {}, ransac_threshold=ransac_threshold)
    if metrics is not None:
        card["metrics"] = _card_metrics(metrics, card["sha256"])
    if depth is not None:
        card = _depth_calibration(model, card, *depth)
    try:
        if not in_place:
            files.atomic_write_bytes(out, model.read_bytes())
    except OSError as e:
        fail("export", f"{e.filename or out}: cannot write ({e.strerror or e})", code=1)
    _write_card(out.with_suffix(".json"), card)
    print(f"{out}: card {out.with_suffix('.json')} updated, graph unchanged "
          f"(sha256 {card['sha256'][:12]})")


def _write_card(path: Path, card: dict) -> None:
    """The card written (atomically) at path; a one-line error when it cannot be."""
    from .. import files

    try:
        files.write_json(path, card, sort_keys=False)
    except OSError as e:
        fail("export", f"{e.filename or path}: cannot write ({e.strerror or e})", code=1)


def _depth_calibration(graph: Path, card: dict, data: Path, split: str = "val") -> dict:
    """card with its depth_calibration fitted on data's split (draco_cli.depth_calibration),
    the model run with the card's own settings: graph and card side by side in a scratch
    folder, so that nothing is written beside the output before the fit succeeds."""
    from ..depth_calibration import fit_depth_scale
    from ..errors import DracoError
    from ..runtime import Model
    from .common import progress

    info = _check_calib_data(data, "--depth-calibration", split)
    with tempfile.TemporaryDirectory(prefix="draco-depth-") as tmp:
        link = Path(tmp) / card["file"]
        link.symlink_to(graph.resolve())
        (Path(tmp) / card["file"]).with_suffix(".json").write_text(json.dumps(card))
        try:
            with progress("depth calibration", "instances") as update:
                fitted = fit_depth_scale(Model(str(link), threads=0), info, split,
                                         progress=update)
        except DracoError as e:
            fail("export", f"--depth-calibration: {e}")
    print(f"depth calibration: scale {fitted['scale']:.4f} (interquartile "
          f"{fitted['interquartile'][0]:.3f}-{fitted['interquartile'][1]:.3f}, "
          f"{fitted['instances']} instances of {data}:{split})")
    return dict(card, depth_calibration=fitted)


def _check_calib_data(calib_data: Path, option: str = "--calib-data", split: str = "val"):
    """A draco dataset with a non-empty split (one-line error otherwise)."""
    from ..dataset import load_dataset
    from ..errors import DracoError

    try:
        info = load_dataset(calib_data)
        if not info.split(split):
            fail("export", f"{option} {calib_data}: its {split} split is empty")
    except DracoError as e:
        fail("export", f"{option}: {e}")
    return info


def _requantize(model: Path, out: Path, calib_data: Path, metrics, ransac_threshold,
                test_time: dict) -> None:
    """--int8 on an exported float model: rewritten for ONNX Runtime (if it is not yet),
    quantized; its card is carried over with the quantization recorded."""
    from ..errors import DracoError
    from ..runtime import Model

    check_outputs("export", [("--out", out), ("the model card", out.with_suffix(".json"))],
                  [model, model.with_suffix(".json"), metrics])
    try:
        card = Model(str(model), threads=1).card
    except DracoError as e:
        fail("export", str(e))
    if card.get("quantization"):
        fail("export", f"{model}: already quantized ({card['quantization'].get('format')}); "
             "give the float model")
    _check_calib_data(calib_data)
    if ransac_threshold is not None:
        card.setdefault("pose", {})["ransac_threshold"] = ransac_threshold
    card.update(_test_time(test_time, card))
    _quantize(model, card, out, calib_data, metrics, model)


def _quantize(src: Path, card: dict, out: Path, calib_data: Path, metrics, kept) -> None:
    """Quantize the float graph src (card: its card) into out, and write out's card.
    kept: src when it stays beside (named in the card), None for a temporary file."""
    import onnx

    from ..errors import DracoError
    from .. import files
    from ..train.ortgraph import (RUNTIME, STRIDE, applied, calibration_images, compare,
                                  optimize, quantize_int8)

    size = tuple(card.get("input", {}).get("size") or (128, 128))
    # The optimized float graph is scratch (calibration and the comparison read it), so it
    # goes to a temporary folder, not beside the output where a killed run would leave it.
    scratch = tempfile.TemporaryDirectory(prefix="draco-int8-")
    tmp = Path(scratch.name) / f"{out.stem}.opt.onnx"
    try:
        onnx.save(optimize(onnx.load(str(src)), size), str(tmp))
        try:
            images = calibration_images(calib_data, size)
            held_out = calibration_images(calib_data, size, start=5)
        except DracoError as e:
            fail("export", f"--calib-data: {e}")
        settings = quantize_int8(tmp, out, images)
        diff = compare(tmp, out, held_out)
    finally:
        scratch.cleanup()
    passes = applied(size)
    card = dict(card, file=out.name, sha256=files.sha256(out))
    card["graph"] = dict(card.get("graph") or {}, optimized_for="ONNX Runtime, CPU",
                         passes=passes, input_multiple=STRIDE if "resize" in passes else 1)
    card.setdefault("runtime", dict(RUNTIME))
    card["quantization"] = {
        **settings, "calibration_data": f"{calib_data}:val (every 10th view)",
        "float_model": {"file": kept.name if kept else None, "sha256": files.sha256(src)},
        "difference_from_float": diff}
    card["metrics"] = _card_metrics(metrics, card["sha256"]) if metrics else {}
    path = out.with_suffix(".json")
    files.write_json(path, card, sort_keys=False)
    print(f"{out}: INT8 ({settings['convolutions_quantized']} convolutions quantized, "
          f"{out.stat().st_size / 2**20:.1f} MiB), card {path}; against the float model on "
          f"{diff['images']} held-out val views: mask IoU {diff['mask_iou']:.4f}, "
          f"mean |depth| {diff['depth_mean_abs']:.2e}, mean |nocs| {diff['nocs_mean_abs']:.2e}")


def _mask_offset(checkpoint: Path, ds: dict, state: dict) -> float:
    """The mask logit offset that calibrates it to the run's training data (--calibrate-mask)."""
    from ..dataset import load_dataset
    from ..errors import DracoError
    from ..train.export import mask_prior_offset

    root = ds.get("root") or state.get("train", {}).get("data")
    try:
        return mask_prior_offset(load_dataset(root))
    except (DracoError, TypeError) as e:     # TypeError: the run recorded no data folder
        fail("export", f"{checkpoint}: the mask calibration needs the run's training data "
                       f"({e}); or --no-calibrate-mask")


def _frame(checkpoint: Path, net, state: dict, frame_data: Path) -> dict:
    """The documented frame fitted on --frame-data (train.export.estimate_frame)."""
    from ..dataset import load_dataset
    from ..errors import DracoError
    from ..train.export import estimate_frame

    from ..train import NOCS_STAGES

    if state.get("train", {}).get("stage") not in NOCS_STAGES:
        fail("export", f"{checkpoint}: --frame-data needs a checkpoint with a trained NOCS "
                       "branch (stage nocs or supervised)")
    try:
        return estimate_frame(net, load_dataset(frame_data))
    except DracoError as e:
        fail("export", str(e))


def _export_checked(net, out: Path, size, fold, offset: float) -> dict:
    """Write the ONNX graph; its largest difference from PyTorch per output (removed and
    exit 1 past 1e-4 of the output's range: mask and NOCS are sigmoids, depth is
    lo + (hi - lo) * sigmoid)."""
    import numpy as np

    from ..train.export import export_onnx, parity

    export_onnx(net, out, size, fold, offset)
    images = np.random.default_rng(0).random((2, 3, size[1], size[0])).astype(np.float32)
    diff = parity(net, out, images, fold, offset)
    lo, hi = net.cfg.depth_range
    if max(v / (hi - lo) if k == "depth" else v for k, v in diff.items()) > 1e-4:
        out.unlink()
        fail("export", f"{out}: ONNX Runtime differs from PyTorch by {diff}", code=1)
    return diff
