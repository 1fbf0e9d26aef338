"""`draco predict` speed: model latency at batch 1, throughput over many images
(ONNX Runtime through draco's runtime against torch eager on the same network),
and the wall time of a whole `draco predict one.png --out nocs.png` process.

    python benchmarks/predict_speed.py [--model car] [--images 200] [--runs 5]

Prints medians. The torch side loads the weights shipped beside the model
(models/<name>-stage1.pt) when they exist, else the network at random
initialisation of the card's configuration (speed does not depend on the
weights). Photos are the package's examples, cycled.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from timing import median_s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="car")
    ap.add_argument("--images", type=int, default=200)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--runs", type=int, default=5, help="whole-process runs")
    ap.add_argument("--repeats", type=int, default=30, help="batch-1 calls")
    args = ap.parse_args()

    import torch

    import draco_cli
    from draco_cli.files import read_photo
    from draco_cli.runtime import Letterbox, Model
    from draco_cli.train.nets import DracoNet, NetConfig

    examples = sorted((Path(draco_cli.__file__).parent / "examples").glob("car_*.png"))
    model = Model(args.model)
    cfg = model.card.get("network", {})
    weights = model.path.with_name(f"{model.path.stem}-stage1.pt")
    if weights.is_file():
        from draco_cli.train.export import load_checkpoint

        net = load_checkpoint(str(weights))[0]
    else:
        net = DracoNet(NetConfig(**{k: tuple(v) if isinstance(v, list) else v
                                    for k, v in cfg.items()}))
    net.eval()
    photos = [read_photo(p) for p in examples]
    W, H = model.size
    x1 = Letterbox.fit(photos[0].shape[1], photos[0].shape[0], W, H).forward(photos[0])
    x1 = torch.from_numpy(np.ascontiguousarray(x1.transpose(2, 0, 1)[None]))

    t_ort = median_s(lambda: model.predict(photos[:1], batch=1), args.repeats)
    with torch.no_grad():
        t_raw = median_s(lambda: model.session.run(None, {"image": x1.numpy()}), args.repeats)
        t_torch = median_s(lambda: net(x1), args.repeats)
    print(f"batch 1, {W}x{H}: draco runtime (ORT + letterbox) {1e3 * t_ort:.1f} ms, "
          f"ORT session alone {1e3 * t_raw:.1f} ms, torch eager {1e3 * t_torch:.1f} ms: "
          f"{t_torch / t_raw:.2f}x ({torch.get_num_threads()} threads)")

    many = [photos[i % len(photos)] for i in range(args.images)]
    boxed = [Letterbox.fit(p.shape[1], p.shape[0], W, H).forward(p) for p in many]
    xs = torch.from_numpy(np.stack(boxed).transpose(0, 3, 1, 2))
    t0 = time.perf_counter()
    model.predict(many, batch=args.batch)
    t_ort_n = time.perf_counter() - t0
    t0 = time.perf_counter()
    with torch.no_grad():
        for b in range(0, len(xs), args.batch):
            net(xs[b:b + args.batch])
    t_torch_n = time.perf_counter() - t0
    print(f"{args.images} images, batch {args.batch}: draco runtime {args.images / t_ort_n:.1f} "
          f"images/s (maps back at each photo's size), torch eager (network only) "
          f"{args.images / t_torch_n:.1f} images/s: {t_torch_n / t_ort_n:.2f}x")

    draco = Path(sys.executable).with_name("draco")
    cmd = [str(draco)] if draco.exists() else [sys.executable, "-m", "draco_cli"]
    times = []
    with tempfile.TemporaryDirectory(dir=os.getcwd()) as d:
        for i in range(args.runs + 1):
            out = Path(d) / f"{i}.nocs.png"
            t0 = time.perf_counter()
            proc = subprocess.run(cmd + ["predict", str(examples[0]), "--out", str(out),
                                         "--model", args.model, "-q"],
                                  capture_output=True, text=True)
            times.append(time.perf_counter() - t0)
            if proc.returncode not in (0, 1):
                sys.exit(f"draco predict failed: {proc.stderr.strip()}")
    note = "" if model.nocs_trained else " (stage-1 model: writes depth and mask, exit 1)"
    print(f"whole process `draco predict {examples[0].name} --out nocs.png`: median "
          f"{statistics.median(times[1:]):.2f} s over {args.runs} runs (first, cold: "
          f"{times[0]:.2f} s){note}")


if __name__ == "__main__":
    main()
