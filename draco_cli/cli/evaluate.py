"""`draco evaluate`: the paper's tables and figures for an exported model."""
from __future__ import annotations

import json
from pathlib import Path

import typer

from .checks import check_checkpoint, check_number, check_seed, check_threads
from ..refine import REFINE_HELP
from .common import FLIP_HELP, GRABCUT_HELP, ISOLATE_HELP, fail, maybe_progress

HELP = ("Measure an exported model the way the paper does, through the runtime users run "
        "(ONNX Runtime): reconstruction and reconstruction + canonicalization (Chamfer and "
        "NOCS L1 x1e3), depth (L1, abs-rel, photometric), pose mAP of the NOCS protocol, "
        "multiview Chamfer, each with a 95 % bootstrap interval over instances; with --c3dpo "
        "also the Oracle row (ground-truth depth canonicalised by our T_cano) and, with "
        "--baseline-kps, the paper's Baseline-kps row (predicted depth canonicalised the same "
        "way: the stage-2 target); --supervised adds the fully supervised baseline's row. Writes REPORT_DIR/report.md, metrics.json and PNGs.")
EPILOG = ("Example:\n\n  draco evaluate --model car --data data/car --split test --out "
          "reports/car --c3dpo runs/car-c3dpo/c3dpo.pt --baseline-kps")


def evaluate(
    model: str = typer.Option("car", "--model", "-m", help="Shipped model name or .onnx path."),
    data: Path = typer.Option(..., "--data", help="Dataset folder with ground truth."),
    split: str = typer.Option("test", "--split", help="Split to measure."),
    align_split: str = typer.Option("val", "--align-split",
                                    help="Split that fits the one dataset-wide frame transform."),
    out: Path = typer.Option(..., "--out", "-o", help="Report folder."),
    c3dpo: Path = typer.Option(None, "--c3dpo", help="c3dpo.pt: adds the Oracle row (torch)."),
    baseline_kps: bool = typer.Option(False, "--baseline-kps",
                                      help="Add the Baseline-kps row (needs --c3dpo): predicted "
                                           "depth + C3DPO on the ground-truth 2D keypoints, "
                                           "turned into NOCS as the stage-2 target."),
    baseline_depth: str = typer.Option(None, "--baseline-depth",
                                       help="Model (name or .onnx) whose depth Baseline-kps "
                                            "uses, e.g. the stage-1 model (default: --model)."),
    supervised: str = typer.Option(None, "--supervised",
                                   help="Add the fully supervised row: a model (name or "
                                        ".onnx) of `draco train --stage supervised`."),
    resamples: int = typer.Option(1000, "--resamples",
                                  help="Bootstrap resamples of the instances (0: no intervals)."),
    every: int = typer.Option(1, "--every", help="Use every k-th view (1 = all)."),
    flip: bool | None = typer.Option(None, "--flip/--no-flip",
                                     help=FLIP_HELP + " For --model and --supervised.",
                                     show_default=False),
    grabcut: bool | None = typer.Option(None, "--grabcut/--no-grabcut",
                                        help=GRABCUT_HELP + " For --model and --supervised.",
                                        show_default=False),
    isolate: bool | None = typer.Option(None, "--isolate/--no-isolate",
                                        help=ISOLATE_HELP + " For --model and --supervised.",
                                        show_default=False),
    refine: bool | None = typer.Option(None, "--refine/--no-refine",
                                       help=REFINE_HELP + " For --model and --supervised.",
                                       show_default=False),
    threads: int = typer.Option(0, "--threads", help="ONNX Runtime threads (0 = all cores)."),
    seed: int = typer.Option(0, "--seed", help="Sampling, RANSAC and bootstrap seed."),
    threshold: float = typer.Option(None, "--threshold",
                                    help="RANSAC inlier distance for the model's maps, fraction "
                                         "of the object size (default: the model card's)."),
    quiet: bool = typer.Option(False, "--quiet", "-q"),
) -> None:
    from .. import evaluate as evaluation
    from ..errors import DracoError
    from ..report import write_report

    _check_options(baseline_kps, c3dpo, baseline_depth, resamples, threshold, seed, threads,
                   every)
    try:
        test_time = {"flip": flip, "grabcut": grabcut, "isolate": isolate, "refine": refine}
        net, depth_net, info, c3 = _load_inputs(model, baseline_depth, data, c3dpo, threads,
                                                   test_time)
        sup = _supervised(supervised, threads, test_time)
        with maybe_progress(not quiet, "evaluate", "instances") as update:
            report = evaluation.run(net, info, split, align_split, every=every, c3dpo=c3,
                                    baseline_kps=baseline_kps, depth_net=depth_net,
                                    supervised=sup, resamples=resamples, threshold=threshold, seed=seed,
                                    progress=update)
    except DracoError as e:
        fail("evaluate", str(e))
    except evaluation.NoFrameViews as e:
        fail("evaluate", str(e), code=1)
    try:
        write_report(out, report)
    except OSError as e:
        fail("evaluate", f"{out}: cannot write the report ({e.strerror or e})", code=1)
    print(json.dumps({k: {kk: vv for kk, vv in v.items() if not isinstance(vv, dict)}
                      | v.get("pose_map", {}) for k, v in report.summary.items()}, indent=1))


def _check_options(baseline_kps, c3dpo, baseline_depth, resamples, threshold, seed, threads,
                   every) -> None:
    if baseline_kps and c3dpo is None:
        fail("evaluate", "--baseline-kps: needs --c3dpo (C3DPO turns the keypoints into NOCS)")
    if baseline_depth is not None and not baseline_kps:
        fail("evaluate", "--baseline-depth: only with --baseline-kps")
    if resamples < 0:
        fail("evaluate", "--resamples: must be >= 0")
    check_number("evaluate", "--threshold", threshold, positive=True)
    check_seed("evaluate", seed)
    check_threads("evaluate", threads)
    if every < 1:
        fail("evaluate", "--every: must be >= 1")


def _supervised(name: str | None, threads: int, test_time: dict):
    """The --supervised model (with a trained NOCS branch), or None. test_time: Model's
    flip, grabcut, isolate and refine."""
    if name is None:
        return None
    from ..pipeline import require_nocs
    from ..runtime import Model, ModelError

    sup = Model(name, threads, **test_time)
    if sup.card.get("training", {}).get("stage") != "supervised":
        raise ModelError(f"--supervised {name}: not a model of `draco train --stage "
                         "supervised` (its card says another stage)")
    require_nocs(sup, "--supervised needs a model with trained NOCS")
    return sup


def _load_inputs(model, baseline_depth, data, c3dpo, threads, test_time: dict):
    """The model (with NOCS), Baseline-kps' depth model, the dataset and C3DPO (or None)."""
    from ..dataset import load_dataset
    from ..pipeline import require_nocs
    from ..runtime import Model

    info = load_dataset(data)
    net = Model(model, threads, **test_time)
    depth_net = Model(baseline_depth, threads) if baseline_depth is not None else net
    require_nocs(net, "evaluate measures NOCS, pose and depth of a full model")
    if c3dpo is None:
        return net, depth_net, info, None
    import importlib.util

    if importlib.util.find_spec("torch") is None:
        fail("evaluate", "--c3dpo needs PyTorch: pip install 'draco[train]'")
    check_checkpoint("evaluate", "--c3dpo", c3dpo, ("c3dpo", "model"),
                     "the c3dpo.pt of a draco train --stage c3dpo run")
    from ..train.c3dpo import load as load_c3dpo

    return net, depth_net, info, load_c3dpo(c3dpo)[0]
