"""`draco evaluate`: the paper's tables and figures for an exported model."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import typer

from .common import fail, maybe_progress

HELP = ("Measure an exported model the way the paper does, through the runtime users run "
        "(ONNX Runtime): reconstruction and reconstruction + canonicalization (Chamfer and "
        "NOCS L1 x1e3), depth (L1, abs-rel, photometric), pose mAP of the NOCS protocol, "
        "multiview Chamfer; with --c3dpo also the Oracle row (ground-truth depth "
        "canonicalised by our T_cano). Writes REPORT_DIR/report.md, metrics.json and PNGs.")
EPILOG = ("Example:\n\n  draco evaluate --model car --data data/car --split test --out "
          "reports/car --c3dpo runs/car-c3dpo/c3dpo.pt")


def evaluate(
    model: str = typer.Option("car", "--model", "-m", help="Shipped model name or .onnx path."),
    data: Path = typer.Option(..., "--data", help="Dataset folder with ground truth."),
    split: str = typer.Option("test", "--split", help="Split to measure."),
    align_split: str = typer.Option("val", "--align-split",
                                    help="Split that fits the one dataset-wide frame transform."),
    out: Path = typer.Option(..., "--out", "-o", help="Report folder."),
    c3dpo: Path = typer.Option(None, "--c3dpo", help="c3dpo.pt: adds the Oracle row (torch)."),
    every: int = typer.Option(1, "--every", help="Use every k-th view (1 = all)."),
    threads: int = typer.Option(0, "--threads", help="ONNX Runtime threads (0 = all cores)."),
    seed: int = typer.Option(0, "--seed", help="Sampling and RANSAC seed."),
    threshold: float = typer.Option(None, "--threshold",
                                    help="RANSAC inlier distance for the model's maps, fraction "
                                         "of the object size (default: the model card's)."),
    quiet: bool = typer.Option(False, "--quiet", "-q"),
) -> None:
    from .. import evaluate as E
    from .. import io
    from ..dataset import DatasetError, load_dataset, load_instance
    from ..runtime import Model, ModelError

    try:
        info = load_dataset(data)
        net = Model(model, threads)
    except (DatasetError, ModelError) as e:
        fail("evaluate", str(e))
    if not net.nocs_trained:
        fail("evaluate", f"{net.path.name}: this model has no trained NOCS head (stage-1 "
             "model); evaluate measures NOCS, pose and depth of a full model")
    names = {s: info.split(s) for s in (align_split, split)}
    for s, n in names.items():
        if not n:
            fail("evaluate", f"{info.root / 'dataset.json'}: split {s!r} is empty or missing")
    if every < 1:
        fail("evaluate", "--every: must be >= 1")
    oracle = None
    if c3dpo is not None:
        import importlib.util

        if importlib.util.find_spec("torch") is None:
            fail("evaluate", "--c3dpo needs PyTorch: pip install 'draco[train]'")
        if not c3dpo.is_file():
            fail("evaluate", f"{c3dpo}: file not found")
        oracle = _oracle_maps(info, names, c3dpo)
    from ..pose import THRESHOLD

    thresholds = {"model": threshold or net.ransac_threshold or THRESHOLD, "oracle": THRESHOLD}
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
        pairs = {"model": ([], [])}
        if oracle:
            pairs["oracle"] = ([], [])
        for d, views, maps in instances(align_split, update):
            for v, m in zip(views, maps):
                a, b = E.sample_pairs(m["nocs"], m["mask"] > 0.5, d.nocs[v], d.mask[v], 256, rng)
                pairs["model"][0].append(a)
                pairs["model"][1].append(b)
                if oracle and (d.name, v) in oracle:
                    a, b = E.sample_pairs(oracle[d.name, v], d.mask[v], d.nocs[v], d.mask[v], 256,
                                          rng)
                    pairs["oracle"][0].append(a)
                    pairs["oracle"][1].append(b)
        F = {k: E.fit_similarity(np.concatenate(a), np.concatenate(b)) for k, (a, b) in
             pairs.items()}
        rows = {k: E.Row() for k in F}
        example = None
        # 2. The measured split.
        for d, views, maps in instances(split, update):
            fused = {k: [] for k in F}
            gt_union = []
            for v, m in zip(views, maps):
                mask, depth = m["mask"] > 0.5, m["depth"]
                gt_m = d.mask[v]
                row = rows["model"]
                row.mask_iou.append(float((mask & gt_m).sum() / max((mask | gt_m).sum(), 1)))
                if gt_m.any():
                    err = np.abs(depth[gt_m] - d.depth[v][gt_m])
                    row.depth_l1.append(float(err.mean()))
                    row.depth_absrel.append(float((err / d.depth[v][gt_m]).mean()))
                nb = [u for u in (v - 1, v + 1) if 0 <= u < len(d.rgb)]
                row.photometric.append(E.photometric_error(
                    d.rgb[v] / 255.0, [d.rgb[u] / 255.0 for u in nb], depth, d.K,
                    d.T_world_cam[v], [d.T_world_cam[u] for u in nb], gt_m))
                gt_union.append(d.nocs[v][gt_m & (d.nocs[v].max(-1) > 0)])
                cands = [("model", m["nocs"], mask, depth)]
                if oracle and (d.name, v) in oracle:
                    cands.append(("oracle", oracle[d.name, v], gt_m, d.depth[v]))
                for key, nocs, msk, dep in cands:
                    reflect = bool(np.linalg.det(F[key].R) < 0)
                    doc = E.nocs_scores(rows[key], F[key], nocs, msk, d.nocs[v], gt_m, rng,
                                        reflect)
                    if doc is None:
                        continue
                    fused[key].append(doc[msk])
                    E.pose_scores(rows[key], doc, msk, dep, d.K, d.T_world_cam[v],
                                  d.bbox_extent if d.bbox_extent is not None else _extent(d),
                                  seed + v, thresholds[key])
                if example is None:
                    example = (d.rgb[v], m, d.nocs[v], F["model"])
            gt_all = E.prune(np.concatenate(gt_union), 8000, rng)
            for key, parts in fused.items():
                if parts:
                    rows[key].multiview.append(1e3 * E.chamfer_distance(
                        E.prune(np.concatenate(parts), 8000, rng), gt_all))
    summary = {k: E.summarise(r) for k, r in rows.items()}
    try:
        _write_report(out, net, info, split, align_split, every, F, summary, rows, example, E,
                      {k: thresholds[k] for k in rows}, io)
    except OSError as e:
        fail("evaluate", f"{out}: cannot write the report ({e.strerror or e})", code=1)
    print(json.dumps({k: {kk: vv for kk, vv in v.items() if not isinstance(vv, dict)}
                      | v.get("pose_map", {}) for k, v in summary.items()}, indent=1))


def _extent(d) -> list[float]:
    """The instance's box extent from its GT NOCS (when instance.json has none)."""
    pts = d.nocs[d.mask & (d.nocs.max(-1) > 0)]
    return (2 * np.abs(pts - 0.5).max(0) * d.diagonal).tolist()


def _oracle_maps(info, names, c3dpo_path) -> dict:
    """N_depth from ground-truth depth with our T_cano, {(instance, view): (H, W, 3)}."""
    from .. import canon
    from ..dataset import load_instance
    from ..train import c3dpo as C
    from ..train.tcano import compute

    model, _ = C.load(c3dpo_path)
    maps = {}
    for s, ns in names.items():
        res = compute(info, ns, model, lambda d: d.depth if d.depth is not None else
                      load_instance(info, d.name).depth)
        for i, name in enumerate(ns):
            d = load_instance(info, name)
            for j in np.flatnonzero((res.instance == i) & res.valid):
                v = int(res.view[j])
                maps[name, v] = canon.n_depth(res.M[j], d.depth[v], d.mask[v], d.K)
    return maps


def _write_report(out, net, info, split, align_split, every, F, summary, rows, example, E,
                  thresholds, io) -> None:
    from ..viz import colorize_depth, label, line_plot, nocs_to_rgb8

    out.mkdir(parents=True, exist_ok=True)
    curves = {k: E.ap_curves(r) for k, r in rows.items() if r.poses}
    io.write_png(out / "map_rotation.png", line_plot(
        E.DEG_CURVE, {k: c[0] for k, c in curves.items()}, "rotation mAP", "degrees"))
    io.write_png(out / "map_translation.png", line_plot(
        E.CM_CURVE, {k: c[1] for k, c in curves.items()}, "translation mAP", "cm"))
    if example is not None:
        rgb, m, gt_nocs, F_model = example
        mask = m["mask"] > 0.5
        doc = np.clip(F_model(m["nocs"].reshape(-1, 3)).reshape(m["nocs"].shape), 0, 1)
        tiles = [label(rgb, "input"), label(nocs_to_rgb8(m["nocs"], mask), "NOCS (model)"),
                 label(nocs_to_rgb8(doc, mask), "NOCS (GT frame)"),
                 label(nocs_to_rgb8(gt_nocs, gt_nocs.max(-1) > 0), "GT NOCS"),
                 label(colorize_depth(m["depth"], mask), "depth")]
        io.write_png(out / "example.png", np.concatenate(tiles, 1))
    metrics = {"model": net.path.name, "sha256": net.card.get("sha256"),
               "data": str(info.root), "split": split, "align_split": align_split,
               "every": every, "frame_transform": {k: f.to_json() for k, f in F.items()},
               "ransac_threshold": thresholds,
               "summary": summary}
    io.write_json(out / "metrics.json", metrics)
    io.atomic_write_bytes(out / "report.md", _markdown(metrics, E).encode())


def _markdown(m: dict, E) -> str:
    s = m["summary"]
    fmt = lambda v: f"{v:.3f}" if isinstance(v, float) else "n/a" if v is None else str(v)  # noqa: E731
    lines = [f"# draco evaluate: {m['model']} on {m['data']} ({m['split']} split)", "",
             f"Views: {s['model']['views']} (every {m['every']}); frame transform fitted on "
             f"the {m['align_split']} split.", "",
             "| row | Chamfer recon | L1 recon | Chamfer recon+canon | L1 recon+canon | "
             "multiview Chamfer |", "|---|---|---|---|---|---|"]
    for k, r in s.items():
        lines.append(f"| {k} | {fmt(r['chamfer_recon'])} | {fmt(r['l1_recon'])} | "
                     f"{fmt(r['chamfer_recon_canon'])} | {fmt(r['l1_recon_canon'])} | "
                     f"{fmt(r['multiview_chamfer'])} |")
    lines += ["", "| row | " + " | ".join(f"({d} deg, {c} cm)" for d, c in E.TABLE_POSE)
              + " | IoU 25 | IoU 50 | median rot. err. (deg) | median transl. err. (cm) |",
              "|---|" + "---|" * (len(E.TABLE_POSE) + 4)]
    for k, r in s.items():
        if "pose_map" in r:
            lines.append(f"| {k} | " + " | ".join(fmt(v) for v in r["pose_map"].values())
                         + f" | {fmt(r['iou_map']['iou25'])} | {fmt(r['iou_map']['iou50'])} | "
                         f"{fmt(r['rotation_error_median_deg'])} | "
                         f"{fmt(r['translation_error_median_cm'])} |")
    r = s["model"]
    lines += ["", "| depth L1 | depth abs-rel | photometric | mask IoU |", "|---|---|---|---|",
              f"| {fmt(r['depth_l1'])} | {fmt(r['depth_absrel'])} | {fmt(r['photometric'])} | "
              f"{fmt(r['mask_iou'])} |", "",
              "![rotation mAP](map_rotation.png) ![translation mAP](map_translation.png)", "",
              "![example](example.png)", "", "## Definitions", ""]
    doc = E.__doc__.split("Definitions (also written into the report):")[1].strip()
    lines += [doc, ""]
    for k, f in m["frame_transform"].items():
        lines.append(f"Frame transform ({k}): scale {f['s']:.4f}, reflection {f['reflection']}.")
    lines.append("RANSAC inlier distance: " + ", ".join(
        f"{k} {t:g}" for k, t in m["ransac_threshold"].items()) + " of the object size.")
    return "\n".join(lines) + "\n"
