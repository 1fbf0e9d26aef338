"""The report of `draco evaluate`: report.md, metrics.json and its figures.

Writes what draco_cli.evaluate.run measured; the definitions every report
carries are DEFINITIONS.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from . import files
from .conventions import valid_nocs
from .evaluate import CM_CURVE, DEG_CURVE, TABLE_POSE, Report, ap_curves

DEFINITIONS = """\
- frame transform F: one similarity (reflection allowed) from the model's
  NOCS frame to the GT NOCS frame, fitted on the alignment split (val) by
  least squares over pixels inside both masks; applied unchanged to the test
  split ("reconstruction + canonicalization").
- instance-wise alignment: the same fit per view ("reconstruction").
- Chamfer: 2-way, mean of squared nearest-neighbour distances between the
  predicted NOCS points (predicted mask) and the GT NOCS points (GT mask),
  NOCS units (box diagonal 1), x1e3.
- NOCS L1: mean over pixels inside both masks of the mean absolute
  coordinate difference, x1e3 (views whose masks do not overlap have none).
- depth L1: mean |D - D_gt| over the GT mask (scene units); abs-rel the same
  divided by D_gt; photometric: L_ph (alpha 0.15, SSIM 3x3) of both
  neighbouring views warped into the view with the predicted depth, GT mask.
- pose: NOCS protocol with our RANSAC on (F(NOCS), predicted depth) inside
  the predicted mask; GT pose from the camera; GT size the instance's box;
  1 cm = 0.01 scene units; score = RANSAC inlier ratio; all-point AP;
  RANSAC inlier distance: the model card's (matched on val to the model's
  depth error), 0.03 of the object size for the Oracle's true depth.
- multiview: union of all views' F(NOCS) points against the union of GT
  NOCS points, both randomly pruned to 8000 points (as X-NOCS), Chamfer x1e3.
- every row is measured on the same views: a view where a row has no map
  (too few object pixels, no T_cano) counts as a failed pose in its mAP.
- supervised: the same network trained by `draco train --stage supervised`
  (depth and mask as DRACO's, its NOCS branch by L1 on ground-truth NOCS:
  the only model here that saw ground truth), measured exactly as the model.
- Oracle: ground-truth depth turned into NOCS by our T_cano (C3DPO on the
  ground-truth 2D keypoints, the stage-2 target's geometry), inside the GT mask.
- Baseline-kps (the paper's): the same, from the network's predicted depth
  instead (the model's own, or --baseline-depth, e.g. the stage-1 model):
  exactly the stage-2 training target, computed on the test views; RANSAC
  inlier distance the model's (same depth).
- [lo, hi]: 95 % percentile bootstrap interval over instances: the measured
  split's instances resampled with replacement (all views of a drawn
  instance; 1,000 resamples unless --resamples, seeded with --seed, the same
  draws for every row), every figure recomputed on each resample."""


def write_report(out: Path, report: Report) -> None:
    """REPORT_DIR/report.md, metrics.json, the mAP curves and an example figure."""
    from .viz import colorize_depth, label, line_plot, nocs_to_rgb8

    out.mkdir(parents=True, exist_ok=True)
    curves = {k: ap_curves(r) for k, r in report.rows.items() if r.poses}
    files.write_png(out / "map_rotation.png", line_plot(
        DEG_CURVE, {k: c[0] for k, c in curves.items()}, "rotation mAP", "degrees"))
    files.write_png(out / "map_translation.png", line_plot(
        CM_CURVE, {k: c[1] for k, c in curves.items()}, "translation mAP", "cm"))
    if report.example is not None:
        rgb, m, gt_nocs, F_model = report.example
        mask = m.foreground
        doc = np.clip(F_model(m.nocs.reshape(-1, 3)).reshape(m.nocs.shape), 0, 1)
        tiles = [label(rgb, "input"), label(nocs_to_rgb8(m.nocs, mask), "NOCS (model)"),
                 label(nocs_to_rgb8(doc, mask), "NOCS (GT frame)"),
                 label(nocs_to_rgb8(gt_nocs, valid_nocs(gt_nocs)), "GT NOCS"),
                 label(colorize_depth(m.depth, mask), "depth")]
        files.write_png(out / "example.png", np.concatenate(tiles, 1))
    metrics = report.metrics()
    files.write_json(out / "metrics.json", metrics)
    files.atomic_write_bytes(out / "report.md", markdown(metrics).encode())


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


def markdown(m: dict) -> str:
    """report.md of a metrics dict (Report.metrics())."""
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
    if m.get("supervised"):
        lines += [f"supervised: {m['supervised']}, the fully supervised baseline (its NOCS "
                  "branch trained with L1 on ground-truth NOCS; not DRACO).", ""]
    if m.get("baseline_depth"):
        lines += [f"Baseline-kps depth: {m['baseline_depth']}.", ""]
    mirrored = [k for k, on in (m.get("mirror_average") or {}).items() if on]
    if mirrored:
        lines += [f"Mirror-averaged maps (--flip): {', '.join(mirrored)}.", ""]
    if m.get("depth_scale", 1.0) != 1.0:
        lines += [f"Model depth times {m['depth_scale']:.4f} (its card's depth calibration).",
                  ""]
    lines += ["| row | Chamfer recon | L1 recon | Chamfer recon+canon | L1 recon+canon | "
              "multiview Chamfer |", "|---|---|---|---|---|---|"]
    for k, r in s.items():
        lines.append(f"| {k} | " + " | ".join(_cell(r, f) for f in (
            "chamfer_recon", "l1_recon", "chamfer_recon_canon", "l1_recon_canon",
            "multiview_chamfer")) + " |")
    lines += ["", "| row | " + " | ".join(f"({d} deg, {c} cm)" for d, c in TABLE_POSE)
              + " | IoU 25 | IoU 50 | median rot. err. (deg) | median transl. err. (cm) |",
              "|---|" + "---|" * (len(TABLE_POSE) + 4)]
    for k, r in s.items():
        if "pose_map" in r:
            cells = [_cell(r, "pose_map", f"{d}deg_{c}cm", digits=1) for d, c in TABLE_POSE]
            cells += [_cell(r, "iou_map", f"iou{t}", digits=1) for t in (25, 50)]
            cells += [_cell(r, f, digits=2) for f in ("rotation_error_median_deg",
                                                      "translation_error_median_cm")]
            lines.append(f"| {k} | " + " | ".join(cells) + " |")
    lines += ["", "| row | depth L1 | depth abs-rel | photometric | mask IoU |",
              "|---|---|---|---|---|"]
    for k, r in s.items():
        if r.get("mask_iou") is not None:       # the rows of networks
            lines.append(f"| {k} | " + " | ".join(_cell(r, f) for f in (
                "depth_l1", "depth_absrel", "photometric", "mask_iou")) + " |")
    lines += ["", "![rotation mAP](map_rotation.png) ![translation mAP](map_translation.png)", "",
              "![example](example.png)", "", "## Definitions", ""]
    lines += [DEFINITIONS, ""]
    for k, f in m["frame_transform"].items():
        lines.append(f"Frame transform ({k}): scale {f['s']:.4f}, reflection {f['reflection']}.")
    lines.append("RANSAC inlier distance: " + ", ".join(
        f"{k} {t:g}" for k, t in m["ransac_threshold"].items()) + " of the object size.")
    return "\n".join(lines) + "\n"
