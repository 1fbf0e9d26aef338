"""Inference latency: ONNX Runtime (what the CLI runs) against PyTorch eager, batch 1,
and training throughput (images per second, forward + backward + warps).

    python benchmarks/latency.py [--checkpoint runs/car-stage1/checkpoint.pt] [--size 128]

Prints medians. Without a checkpoint the default network is used at random
initialisation (latency does not depend on the weights). The training figure here is a
synthetic float32 step; the real trainer's throughput, old against new side by side, is
benchmarks/train_speed.py (docs/RESULTS.md, "Training throughput").
"""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from timing import median_s
import torch

from draco_cli.train.export import export_onnx, load_checkpoint
from draco_cli.train.nets import DracoNet, NetConfig


def median_ms(fn, n: int) -> float:
    return 1000 * median_s(fn, n)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint")
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--repeats", type=int, default=30)
    args = ap.parse_args()
    import onnxruntime as ort

    net = load_checkpoint(args.checkpoint)[0] if args.checkpoint else DracoNet(NetConfig())
    net.eval()
    x = np.random.default_rng(0).random((1, 3, args.size, args.size)).astype(np.float32)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "m.onnx"
        export_onnx(net, path, (args.size, args.size))
        opts = ort.SessionOptions()
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        t_ort = median_ms(lambda: sess.run(None, {"image": x}), args.repeats)
    xt = torch.from_numpy(x)
    with torch.no_grad():
        t_torch = median_ms(lambda: net(xt), args.repeats)
    print(f"batch 1, {args.size}x{args.size}: ONNX Runtime {t_ort:.1f} ms, torch eager "
          f"{t_torch:.1f} ms, speed-up {t_torch / t_ort:.2f}x ({torch.get_num_threads()} threads)")

    # Training throughput: the stage-1 step (forward without NOCS, two warps, losses, backward).
    from draco_cli.train import losses
    from draco_cli.train.warp import inverse_warp

    train_net = DracoNet(NetConfig()).train()
    opt = torch.optim.Adam(train_net.parameters(), 1e-4)
    b = 8
    img = torch.rand(b, 3, args.size, args.size)
    src = torch.rand(b, 2, 3, args.size, args.size)
    K = torch.tensor([[140.0, 0, 63.5], [0, 140.0, 63.5], [0, 0, 1]]).repeat(b, 1, 1)
    T = torch.eye(4).repeat(b, 2, 1, 1)
    T[..., 0, 3] = 0.05
    mask = torch.ones(b, 1, args.size, args.size)

    def step():
        out = train_net(img, with_nocs=False)
        loss = sum(losses.photometric(inverse_warp(src[:, k], out["depth"], K, T[:, k])[0], img, mask)
                   for k in range(2)) + losses.mask_bce(out["mask_logits"], mask)
        opt.zero_grad()
        loss.backward()
        opt.step()

    ms = median_ms(step, 10)
    print(f"training: {ms:.0f} ms per step of {b} triplets = {1000 * b / ms:.1f} images/s")


if __name__ == "__main__":
    main()
