"""`draco export`: a training checkpoint -> ONNX model + model card."""
from __future__ import annotations

import json
import math
from pathlib import Path

import typer

from .checks import check_checkpoint, check_outputs
from .common import fail

HELP = ("Export a training checkpoint to one ONNX graph (image -> depth, mask, nocs; dynamic "
        "batch and size, opset 17) with its model card beside it, after checking ONNX Runtime "
        "against PyTorch on the same inputs.")
EPILOG = "Example:\n\n  draco export runs/car-stage1/checkpoint.pt -o models/car.onnx"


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
    checkpoint: Path = typer.Argument(..., help="checkpoint.pt of a draco train run."),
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
) -> None:
    import importlib.util

    if importlib.util.find_spec("torch") is None:
        fail("export", "exporting needs PyTorch: pip install 'draco[train]'")
    import numpy as np

    from ..train.export import load_checkpoint, sha256, write_card

    if ransac_threshold is not None and not 0 < ransac_threshold < 1:
        fail("export", "--ransac-threshold: must be in (0, 1)")
    if out.suffix.lower() != ".onnx":
        fail("export", f"--out {out}: the model must be an .onnx file (its card is written "
             "beside it as .json)")
    check_outputs("export", [("--out", out), ("the model card", out.with_suffix(".json"))],
                  [checkpoint, metrics, checkpoint.parent / "config.json"])
    check_checkpoint("export", "checkpoint", checkpoint, ("model", "net"),
                     "a checkpoint.pt of a draco train run")
    try:
        net, state = load_checkpoint(checkpoint)
    except (TypeError, KeyError, RuntimeError) as e:   # another network's weights
        fail("export", f"{checkpoint}: its weights do not fit draco's network "
             f"({str(e).splitlines()[0][:200]})")
    run = checkpoint.parent
    cfg = json.loads((run / "config.json").read_text()) if (run / "config.json").is_file() else {}
    ds = cfg.get("dataset", {})
    size = tuple(ds.get("image_size", (128, 128)))
    offset = _mask_offset(checkpoint, ds, state) if calibrate_mask else 0.0
    frame = _frame(checkpoint, net, state, frame_data) if frame_data is not None else None
    fold = (np.array(frame["A"]), np.array(frame["b"])) if frame is not None else None
    diff = _export_checked(net, out, size, fold, offset)
    root = Path(ds.get("root", ""))
    K = json.loads((root / "dataset.json").read_text()).get("K") \
        if (root / "dataset.json").is_file() else None
    measured = _card_metrics(metrics, sha256(out)) if metrics else None
    card = write_card(out, net, state, measured,
                      category=ds.get("category"), input_size=list(size), intrinsics=K,
                      parity_max_abs=diff, dataset=ds, frame=frame, mask_offset=offset,
                      pose={"ransac_threshold": ransac_threshold} if ransac_threshold else {})
    print(f"{out}: exported ({out.stat().st_size / 2**20:.1f} MiB), card {card}, "
          f"parity {max(diff.values()):.2e}")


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

    if state.get("train", {}).get("stage") not in ("nocs", "supervised"):
        fail("export", f"{checkpoint}: --frame-data needs a checkpoint with a trained NOCS "
                       "branch (stage nocs or supervised)")
    try:
        return estimate_frame(net, load_dataset(frame_data))
    except DracoError as e:
        fail("export", str(e))


def _export_checked(net, out: Path, size, fold, offset: float) -> dict:
    """Write the ONNX graph; its largest difference from PyTorch per output (removed and
    exit 1 past 1e-4)."""
    import numpy as np

    from ..train.export import export_onnx, parity

    export_onnx(net, out, size, fold, offset)
    images = np.random.default_rng(0).random((2, 3, size[1], size[0])).astype(np.float32)
    diff = parity(net, out, images, fold, offset)
    if max(diff.values()) > 1e-4:
        out.unlink()
        fail("export", f"{out}: ONNX Runtime differs from PyTorch by {diff}", code=1)
    return diff
