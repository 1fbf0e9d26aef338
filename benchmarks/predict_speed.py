"""`draco predict` speed: model latency at batch 1, throughput over many images
(ONNX Runtime through draco's runtime against torch eager on the same network),
the achieved GFLOP/s beside a float32 matrix product's measured in the same run,
and the wall time of a whole `draco predict photo.png --out nocs.png` process on a
640x480 photo.

    python benchmarks/predict_speed.py [--model car] [--int8 car-int8.onnx]
        [--images 200] [--runs 5] [--no-torch] [--process-only]

Prints medians. GFLOP/s: 2 x the multiply-adds of the graph's convolutions (from the
shapes ONNX Runtime computes, draco_cli.train.ortgraph.conv_flops; norms, activations
and resizes are not counted) over the ONNX Runtime session's time alone, at batch 1
and at --batch; the reference is numpy's float32 matrix product (1024 x 1024, all
cores), measured before and after each model's timings (their mean). The torch side
loads the weights shipped beside the model (models/<name>-stage1.pt) when they exist,
else the network at random initialisation of the card's configuration (speed does
not depend on the weights). Photos are the package's examples, cycled.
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
import guard


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="car")
    ap.add_argument("--images", type=int, default=200)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--runs", type=int, default=5, help="whole-process runs")
    ap.add_argument("--repeats", type=int, default=30, help="batch-1 calls")
    ap.add_argument("--int8", help="an INT8 model (draco export --int8) to time beside it")
    ap.add_argument("--no-torch", action="store_true", help="skip torch eager")
    ap.add_argument("--process-only", action="store_true",
                    help="only the whole-process wall times")
    args = ap.parse_args()
    if args.process_only:
        return process_report(args)

    from draco_cli.runtime import Model

    for name in [args.model] + ([args.int8] if args.int8 else []):
        gflops_report(Model(name), args.batch, args.repeats)
    if not args.no_torch:
        torch_report(args)
    process_report(args)


def matmul_gflops(n: int = 1024, repeats: int = 7) -> float:
    """numpy float32 (n x n) @ (n x n), all cores (OpenBLAS' threads): median GFLOP/s."""
    rng = np.random.default_rng(0)
    a, b = rng.random((n, n), np.float32), rng.random((n, n), np.float32)
    return 2 * n ** 3 / median_s(lambda: a @ b, repeats) / 1e9


def gflops_report(model, batch: int, repeats: int) -> None:
    """The session's batch-1 latency and batch throughput as GFLOP/s, against matmul."""
    from draco_cli.train.ortgraph import conv_flops

    W, H = model.size
    flops, convs = conv_flops(model.path, (W, H))
    rng = np.random.default_rng(0)
    x1 = rng.random((1, 3, H, W), np.float32)
    xb = rng.random((batch, 3, H, W), np.float32)
    mm0 = matmul_gflops()
    t1 = median_s(lambda: model.session.run(None, {"image": x1}), repeats)
    tb = median_s(lambda: model.session.run(None, {"image": xb}), max(5, repeats // 4)) / batch
    mm = (mm0 + matmul_gflops()) / 2
    q = " (INT8)" if model.card.get("quantization") else ""
    print(f"{model.path.name}{q}: {flops / 1e9:.3f} GFLOP a {W}x{H} image ({convs} "
          f"convolutions); float32 matmul {mm:.0f} GFLOP/s ({mm0:.0f} before, "
          f"{2 * mm - mm0:.0f} after)")
    for label, t in (("batch 1", t1), (f"batch {batch}", tb)):
        g = flops / t / 1e9
        print(f"  {label}: {1e3 * t:.2f} ms an image, {g:.1f} GFLOP/s = "
              f"{100 * g / mm:.0f} % of matmul")


def torch_report(args) -> None:
    import torch

    import draco_cli
    from draco_cli.files import read_photo
    from draco_cli.letterbox import Letterbox
    from draco_cli.runtime import Model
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


def write_photo(path: Path) -> Path:
    """The 640x480 test photo: the package's car_a.png at 480x480 on a grey canvas."""
    import cv2

    import draco_cli
    example = Path(draco_cli.__file__).parent / "examples" / "car_a.png"
    canvas = np.full((480, 640, 3), 128, np.uint8)
    canvas[:, 80:560] = cv2.resize(cv2.imread(str(example)), (480, 480))
    cv2.imwrite(str(path), canvas)
    return path


def process_report(args) -> None:
    """Wall time of whole `draco predict` processes on a 640x480 photo (car_a centred on
    a grey canvas), for each model given. `python -m draco_cli`, so that the code on
    PYTHONPATH is what runs."""
    cmd = [sys.executable, "-m", "draco_cli"]
    with tempfile.TemporaryDirectory(dir=os.getcwd()) as d:
        photo = write_photo(Path(d) / "photo640x480.png")
        for name in [args.model] + ([args.int8] if args.int8 else []):
            # The first run of each fills a fresh graph cache (draco_cli.graphcache) and is
            # left out of the median; "off" is what a machine without a writable cache gets.
            for cache in (str(Path(d) / "graphs"), "off"):
                times = []
                env = dict(os.environ, DRACO_CACHE_DIR=cache)
                for i in range(args.runs + 1):
                    out = Path(d) / f"{i}.nocs.png"
                    t0 = time.perf_counter()
                    proc = subprocess.run(cmd + ["predict", str(photo), "--out", str(out),
                                                 "--model", name, "-q"],
                                          capture_output=True, text=True, env=env)
                    times.append(time.perf_counter() - t0)
                    if proc.returncode not in (0, 1):
                        sys.exit(f"draco predict failed: {proc.stderr.strip()}")
                label = "graph cache" if cache != "off" else "no graph cache"
                print(f"whole process `draco predict --model {Path(name).name}` on a 640x480 "
                      f"photo, {label}: median {statistics.median(times[1:]):.2f} s over "
                      f"{args.runs} runs (first: {times[0]:.2f} s)")


if __name__ == "__main__":
    guard.run(main)
