"""Stage-1 metrics of an exported model on a dataset split, through ONNX Runtime.

    python benchmarks/eval_stage1.py --model models/car.onnx --data DIR --split test

Mask IoU (prediction > 0.5 against the ground-truth mask, pooled over all
pixels of the split), depth L1 and abs-rel inside the ground-truth mask
(mean over views), the photometric error (L_ph of both neighbouring views warped
in with the predicted depth, GT mask; the paper's Table II), and ONNX Runtime
latency at batch 1. Ground truth is read
here only, for measurement.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from draco_cli.conventions import foreground
from draco_cli.dataset import load_dataset, load_instance
from draco_cli.evaluate import photometric_error
import guard


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--split", default="test")
    ap.add_argument("--every", type=int, default=1, help="use every k-th view")
    ap.add_argument("--json", help="also write the metrics here")
    args = ap.parse_args()
    import onnxruntime as ort

    sess = ort.InferenceSession(args.model, providers=["CPUExecutionProvider"])
    info = load_dataset(args.data)
    inter = union = 0
    l1, absrel, times, ph = [], [], [], []
    for name in info.split(args.split):
        d = load_instance(info, name)
        for v in range(0, len(d.rgb), args.every):
            x = (d.rgb[v].transpose(2, 0, 1)[None] / 255.0).astype(np.float32)
            t0 = time.perf_counter()
            depth, mask, _ = sess.run(["depth", "mask", "nocs"], {"image": x})
            times.append(time.perf_counter() - t0)
            pm, gm = foreground(mask[0, 0]), d.mask[v]
            inter += (pm & gm).sum()
            union += (pm | gm).sum()
            err = np.abs(depth[0, 0][gm] - d.depth[v][gm])
            l1.append(err.mean())
            absrel.append((err / d.depth[v][gm]).mean())
            nb = [u for u in (v - 1, v + 1) if 0 <= u < len(d.rgb)]
            ph.append(photometric_error(d.rgb[v] / 255.0, [d.rgb[u] / 255.0 for u in nb],
                                        depth[0, 0], d.K, d.T_world_cam[v],
                                        [d.T_world_cam[u] for u in nb], gm))
    res = {"split": args.split, "views": len(l1), "mask_iou": float(inter / union),
           "depth_l1": float(np.mean(l1)), "depth_absrel": float(np.mean(absrel)),
           "photometric": float(np.nanmean(ph)),
           "ort_latency_ms_batch1": 1000 * statistics.median(times)}
    print(json.dumps(res))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=1)


if __name__ == "__main__":
    guard.run(main)
