"""`draco evaluate`: the paper's tables and figures for an exported model."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import typer

from ..conventions import valid_nocs
from .checks import check_checkpoint, check_number, check_seed, check_threads
from .common import fail, maybe_progress

HELP = ("Measure an exported model the way the paper does, through the runtime users run "
        "(ONNX Runtime): reconstruction and reconstruction + canonicalization (Chamfer and "
        "NOCS L1 x1e3), depth (L1, abs-rel, photometric), pose mAP of the NOCS protocol, "
        "multiview Chamfer, each with a 95 % bootstrap interval over instances; with --c3dpo "
        "also the Oracle row (ground-truth depth canonicalised by our T_cano) and, with "
        "--baseline-kps, the paper's Baseline-kps row (predicted depth canonicalised the same "
        "way: the stage-2 target). Writes REPORT_DIR/report.md, metrics.json and PNGs.")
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
    resamples: int = typer.Option(1000, "--resamples",
                                  help="Bootstrap resamples of the instances (0: no intervals)."),
    every: int = typer.Option(1, "--every", help="Use every k-th view (1 = all)."),
    threads: int = typer.Option(0, "--threads", help="ONNX Runtime threads (0 = all cores)."),
    seed: int = typer.Option(0, "--seed", help="Sampling, RANSAC and bootstrap seed."),
    threshold: float = typer.Option(None, "--threshold",
                                    help="RANSAC inlier distance for the model's maps, fraction "
                                         "of the object size (default: the model card's)."),
    quiet: bool = typer.Option(False, "--quiet", "-q"),
) -> None:
    from .. import evaluate as evaluation
    from .. import files
    from ..bootstrap import LEVEL
    from ..dataset import DatasetError, load_dataset, load_instance
    from ..metrics import depth_errors, mask_overlap
    from ..pipeline import require_nocs
    from ..runtime import Model, ModelError
    from ..similarity import FrameFit

    if baseline_kps and c3dpo is None:
        fail("evaluate", "--baseline-kps: needs --c3dpo (C3DPO turns the keypoints into NOCS)")
    if baseline_depth is not None and not baseline_kps:
        fail("evaluate", "--baseline-depth: only with --baseline-kps")
    if resamples < 0:
        fail("evaluate", "--resamples: must be >= 0")
    check_number("evaluate", "--threshold", threshold, positive=True)
    check_seed("evaluate", seed)
    check_threads("evaluate", threads)
    try:
        info = load_dataset(data)
        net = Model(model, threads)
        depth_net = Model(baseline_depth, threads) if baseline_depth is not None else net
    except (DatasetError, ModelError) as e:
        fail("evaluate", str(e))
    try:
        require_nocs(net, "evaluate measures NOCS, pose and depth of a full model")
    except ModelError as e:
        fail("evaluate", str(e))
    names = {s: info.split(s) for s in (align_split, split)}
    for s, n in names.items():
        if not n:
            fail("evaluate", f"{info.root / 'dataset.json'}: split {s!r} is empty or missing")
    if every < 1:
        fail("evaluate", "--every: must be >= 1")
    # Rows beside the model's: {row: {(instance, view): (NOCS (H, W, 3), depth (H, W))}}.
    canon = {}
    if c3dpo is not None:
        import importlib.util

        if importlib.util.find_spec("torch") is None:
            fail("evaluate", "--c3dpo needs PyTorch: pip install 'draco[train]'")
        check_checkpoint("evaluate", "--c3dpo", c3dpo, ("c3dpo", "model"),
                         "the c3dpo.pt of a draco train --stage c3dpo run")
        from ..train.c3dpo import load as load_c3dpo

        c3 = load_c3dpo(c3dpo)[0]
        canon["oracle"] = _canon_maps(info, names, c3, every, lambda d: load_instance(
            info, d.name).depth)
        if baseline_kps:
            canon["baseline_kps"] = _canon_maps(info, names, c3, every,
                                                lambda d: _predicted_depth(depth_net, d))
    from ..pose import THRESHOLD

    model_threshold = threshold or net.ransac_threshold or THRESHOLD
    # Baseline-kps poses come from predicted depth too: the model's inlier distance.
    thresholds = {"model": model_threshold, "oracle": THRESHOLD, "baseline_kps": model_threshold}
    rng = np.random.default_rng(seed)
    total = sum(len(n) for n in names.values())
    done = 0

    def instances(s, update):
        nonlocal done
        for name in names[s]:
            try:
                d = load_instance(info, name)
            except DatasetError as e:
                fail("evaluate", str(e))
            if d.depth is None:
                fail("evaluate", f"{info.root / name}: no ground-truth depth/NOCS to measure")
            views = range(0, len(d.rgb), every)
            maps = net.predict([d.rgb[v].astype(np.float32) / 255 for v in views],
                               [float(d.K[0, 0])] * len(views))
            yield d, list(views), maps
            done += 1
            update(done, total)

    with maybe_progress(not quiet, "evaluate", "instances") as update:
        # 1. The one dataset-wide frame transform, on the alignment split.
        frames = {k: FrameFit(rng) for k in ("model", *canon)}     # one rng: one draw order
        for d, views, maps in instances(align_split, update):
            for v, m in zip(views, maps):
                frames["model"].add(m.nocs, m.foreground, d.nocs[v], d.mask[v])
                for key, cmaps in canon.items():
                    if (d.name, v) in cmaps:
                        frames[key].add(cmaps[d.name, v][0], d.mask[v], d.nocs[v], d.mask[v])
        for k, frame in frames.items():
            if not len(frame):
                fail("evaluate", f"{k} row: no view of the {align_split} split has a map to fit "
                     "the frame transform on", code=1)
        F = {k: frame.fit() for k, frame in frames.items()}
        rows = {k: evaluation.Row() for k in F}
        example = None
        # 2. The measured split.
        for d, views, maps in instances(split, update):
            fused = {k: [] for k in F}
            gt_union = []
            extent = d.bbox_extent if d.bbox_extent is not None else _extent(d)
            for v, m in zip(views, maps):
                mask, depth = m.foreground, m.depth
                gt_m = d.mask[v]
                row = rows["model"]
                inter, union = mask_overlap(mask, gt_m)
                row.mask_iou.append(inter / max(union, 1))
                if gt_m.any():
                    l1, absrel = depth_errors(depth, d.depth[v], gt_m)
                    row.depth_l1.append(l1)
                    row.depth_absrel.append(absrel)
                nb = [u for u in (v - 1, v + 1) if 0 <= u < len(d.rgb)]
                row.photometric.append(evaluation.photometric_error(
                    d.rgb[v] / 255.0, [d.rgb[u] / 255.0 for u in nb], depth, d.K,
                    d.T_world_cam[v], [d.T_world_cam[u] for u in nb], gt_m))
                gt_union.append(d.nocs[v][gt_m & valid_nocs(d.nocs[v])])
                cands = {"model": (m.nocs, mask, depth)}
                for key, cmaps in canon.items():
                    if (d.name, v) in cmaps:
                        cands[key] = (cmaps[d.name, v][0], gt_m, cmaps[d.name, v][1])
                for key in F:
                    doc = None
                    if key in cands:
                        nocs, msk, dep = cands[key]
                        reflect = bool(np.linalg.det(F[key].R) < 0)
                        doc = evaluation.nocs_scores(rows[key], F[key], nocs, msk, d.nocs[v], gt_m, rng,
                                            reflect)
                    if doc is None:
                        # Every row on the same views: no map is a failed pose, not a skip.
                        evaluation.missed_pose(rows[key], evaluation.gt_pose(d.T_world_cam[v], extent))
                        continue
                    fused[key].append(doc[msk])
                    evaluation.pose_scores(rows[key], doc, msk, dep, d.K, d.T_world_cam[v], extent,
                                  seed + v, thresholds[key])
                if example is None:
                    example = (d.rgb[v], m, d.nocs[v], F["model"])
            gt_all = evaluation.prune(np.concatenate(gt_union), 8000, rng)
            for key, parts in fused.items():
                if parts:
                    rows[key].multiview.append(1e3 * evaluation.chamfer_distance(
                        evaluation.prune(np.concatenate(parts), 8000, rng), gt_all))
            for r in rows.values():
                r.end_instance()
    summary = {k: evaluation.summarise(r) for k, r in rows.items()}
    if resamples:
        for k, r in rows.items():
            summary[k]["ci95"] = evaluation.intervals(r, resamples, seed)
    protocol = {"dataset_seed": (info.meta.get("generator") or {}).get("seed"),
                "bootstrap": {"unit": "instance", "resamples": resamples, "level": LEVEL,
                              "seed": seed},
                "baseline_depth": depth_net.path.name if "baseline_kps" in rows else None}
    try:
        _write_report(out, net, info, split, align_split, every, F, summary, rows, example, evaluation,
                      {k: thresholds[k] for k in rows}, files, protocol)
    except OSError as e:
        fail("evaluate", f"{out}: cannot write the report ({e.strerror or e})", code=1)
    print(json.dumps({k: {kk: vv for kk, vv in v.items() if not isinstance(vv, dict)}
                      | v.get("pose_map", {}) for k, v in summary.items()}, indent=1))


def _extent(d) -> list[float]:
    """The instance's box extent from its GT NOCS (when instance.json has none)."""
    pts = d.nocs[d.mask & valid_nocs(d.nocs)]
    return (2 * np.abs(pts - 0.5).max(0) * d.diagonal).tolist()


def _canon_maps(info, names, c3dpo_model, every: int, depth_of) -> dict:
    """N_depth as the stage-2 target builds it (train.tcano.compute: C3DPO on the 2D
    keypoints, T_cano with depth_of(instance) (V, H, W), then canon.n_depth inside the
    instance's mask) for the views evaluate measures (every k-th) of both splits:
    {(instance, view): (NOCS (H, W, 3) float32, the depth it came from (H, W))}."""
    from .. import canon
    from ..dataset import load_instance
    from ..train.tcano import compute

    depths = {}

    def remembered(d):                  # compute() sees each instance once; n_depth again
        depths[d.name] = np.asarray(depth_of(d), np.float32)
        return depths[d.name]

    maps = {}
    for ns in names.values():
        res = compute(info, ns, c3dpo_model, remembered)
        for i, name in enumerate(ns):
            d = load_instance(info, name, ground_truth=False)
            for j in np.flatnonzero((res.instance == i) & res.valid & (res.view % every == 0)):
                v = int(res.view[j])
                dep = depths[name][v]
                maps[name, v] = (canon.n_depth(res.M[j], dep, d.mask[v], d.K).astype(np.float32),
                                 dep)
        depths.clear()
    return maps


def _predicted_depth(net, d) -> np.ndarray:
    """The model's depth (V, H, W) for every view of an instance (its photos, its camera)."""
    maps = net.predict([im.astype(np.float32) / 255 for im in d.rgb],
                       [float(d.K[0, 0])] * len(d.rgb))
    return np.stack([m.depth for m in maps])


def _write_report(out, net, info, split, align_split, every, F, summary, rows, example, evaluation,
                  thresholds, files, protocol) -> None:
    from ..viz import colorize_depth, label, line_plot, nocs_to_rgb8

    out.mkdir(parents=True, exist_ok=True)
    curves = {k: evaluation.ap_curves(r) for k, r in rows.items() if r.poses}
    files.write_png(out / "map_rotation.png", line_plot(
        evaluation.DEG_CURVE, {k: c[0] for k, c in curves.items()}, "rotation mAP", "degrees"))
    files.write_png(out / "map_translation.png", line_plot(
        evaluation.CM_CURVE, {k: c[1] for k, c in curves.items()}, "translation mAP", "cm"))
    if example is not None:
        rgb, m, gt_nocs, F_model = example
        mask = m.foreground
        doc = np.clip(F_model(m.nocs.reshape(-1, 3)).reshape(m.nocs.shape), 0, 1)
        tiles = [label(rgb, "input"), label(nocs_to_rgb8(m.nocs, mask), "NOCS (model)"),
                 label(nocs_to_rgb8(doc, mask), "NOCS (GT frame)"),
                 label(nocs_to_rgb8(gt_nocs, valid_nocs(gt_nocs)), "GT NOCS"),
                 label(colorize_depth(m.depth, mask), "depth")]
        files.write_png(out / "example.png", np.concatenate(tiles, 1))
    metrics = {"model": net.path.name, "sha256": net.card.get("sha256"),
               "data": str(info.root), "split": split, "align_split": align_split,
               "every": every, "frame_transform": {k: f.to_json() for k, f in F.items()},
               "ransac_threshold": thresholds, **protocol,
               "summary": summary}
    files.write_json(out / "metrics.json", metrics)
    files.atomic_write_bytes(out / "report.md", _markdown(metrics, evaluation).encode())


def _cell(r: dict, *key: str, digits: int = 3) -> str:
    """One figure of a summary row r as "value [lo, hi]" (its bootstrap interval, when the
    report has one); key: the path into the row, e.g. ("pose_map", "30deg_15cm")."""
    v, ci = r, r.get("ci95")
    for k in key:
        v = v.get(k) if isinstance(v, dict) else None
        ci = ci.get(k) if isinstance(ci, dict) else None
    if v is None:
        return "n/a"
    text = f"{v:.{digits}f}"
    return text + (f" [{ci[0]:.{digits}f}, {ci[1]:.{digits}f}]" if ci else "")


def _markdown(m: dict, evaluation) -> str:
    s = m["summary"]
    seed = m.get("dataset_seed")
    boot = m.get("bootstrap", {})
    lines = [f"# draco evaluate: {m['model']} on {m['data']} ({m['split']} split)", "",
             f"Dataset seed (dataset.json generator.seed): "
             f"{seed if seed is not None else 'not recorded'}. Views: {s['model']['views']} "
             f"of {s['model'].get('instances', '?')} instances (every {m['every']}); frame "
             f"transform fitted on the {m['align_split']} split.", ""]
    if boot.get("resamples"):
        lines += [f"[lo, hi]: 95 % bootstrap interval over instances ({boot['resamples']} "
                  f"resamples, seed {boot['seed']}).", ""]
    if m.get("baseline_depth"):
        lines += [f"Baseline-kps depth: {m['baseline_depth']}.", ""]
    lines += ["| row | Chamfer recon | L1 recon | Chamfer recon+canon | L1 recon+canon | "
              "multiview Chamfer |", "|---|---|---|---|---|---|"]
    for k, r in s.items():
        lines.append(f"| {k} | " + " | ".join(_cell(r, f) for f in (
            "chamfer_recon", "l1_recon", "chamfer_recon_canon", "l1_recon_canon",
            "multiview_chamfer")) + " |")
    lines += ["", "| row | " + " | ".join(f"({d} deg, {c} cm)" for d, c in evaluation.TABLE_POSE)
              + " | IoU 25 | IoU 50 | median rot. err. (deg) | median transl. err. (cm) |",
              "|---|" + "---|" * (len(evaluation.TABLE_POSE) + 4)]
    for k, r in s.items():
        if "pose_map" in r:
            cells = [_cell(r, "pose_map", f"{d}deg_{c}cm", digits=1) for d, c in evaluation.TABLE_POSE]
            cells += [_cell(r, "iou_map", f"iou{t}", digits=1) for t in (25, 50)]
            cells += [_cell(r, f, digits=2) for f in ("rotation_error_median_deg",
                                                      "translation_error_median_cm")]
            lines.append(f"| {k} | " + " | ".join(cells) + " |")
    r = s["model"]
    lines += ["", "| depth L1 | depth abs-rel | photometric | mask IoU |", "|---|---|---|---|",
              "| " + " | ".join(_cell(r, f) for f in ("depth_l1", "depth_absrel", "photometric",
                                                    "mask_iou")) + " |", "",
              "![rotation mAP](map_rotation.png) ![translation mAP](map_translation.png)", "",
              "![example](example.png)", "", "## Definitions", ""]
    doc = evaluation.__doc__.split("Definitions (also written into the report):")[1].strip()
    lines += [doc, ""]
    for k, f in m["frame_transform"].items():
        lines.append(f"Frame transform ({k}): scale {f['s']:.4f}, reflection {f['reflection']}.")
    lines.append("RANSAC inlier distance: " + ", ".join(
        f"{k} {t:g}" for k, t in m["ransac_threshold"].items()) + " of the object size.")
    return "\n".join(lines) + "\n"
