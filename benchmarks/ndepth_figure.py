"""Training views beside their stage-2 target and the network's NOCS: input | N_depth |
predicted NOCS | GT NOCS, one row per view.

    python benchmarks/ndepth_figure.py --data data/airplane \
        --run runs/airplane-stage2b --checkpoint runs/airplane-stage2b/checkpoint.pt \
        --out docs/img/ndepth_airplane.png

N_depth is the run's cached T_cano (RUN/canon.npz) applied to the
checkpoint's depth, the target the NOCS decoder trains on. Both it and the
prediction are shown in the GT frame through one similarity fitted to the
GT on the shown views' N_depth (the learned frame is arbitrary). Prints the
mean point error of each against the GT after that fit (NOCS units). GT is
read for this measurement only.
"""
from __future__ import annotations

import argparse

import numpy as np
import torch

from split_maps import in_frame

from draco_cli import files
from draco_cli.canon import n_depth
from draco_cli.dataset import load_dataset, load_instance
from draco_cli.geometry.similarity import fit_similarity
from draco_cli.train.export import load_checkpoint
from draco_cli.viz import nocs_to_rgb8
import guard


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--run", required=True, help="stage-2 run folder (its canon.npz)")
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--instances", default="0,7,33,101", help="training instance indices")
    ap.add_argument("--views", default="0,25", help="view indices per instance")
    args = ap.parse_args()
    info = load_dataset(args.data)
    names = info.split("train")
    z = np.load(f"{args.run}/canon.npz")
    net = load_checkpoint(args.checkpoint)[0]
    rows = []
    for i in map(int, args.instances.split(",")):
        d = load_instance(info, names[i])
        for v in map(int, args.views.split(",")):
            j = np.flatnonzero((z["instance"] == i) & (z["view"] == v))[0]
            with torch.no_grad():
                out = net(torch.from_numpy(d.rgb[v:v + 1]).permute(0, 3, 1, 2).float() / 255)
            m = d.mask[v]
            depth = out["depth"][0, 0].numpy().astype(np.float64)
            target = n_depth(z["M"][j], depth, m, d.K) if z["valid"][j] else np.zeros(
                m.shape + (3,))
            rows.append((d.rgb[v], target, out["nocs"][0].permute(1, 2, 0).numpy(), d.nocs[v], m))
    F = fit_similarity(np.concatenate([r[1][r[4]] for r in rows]),
                       np.concatenate([r[3][r[4]] for r in rows]))
    for k, col in ((1, "N_depth"), (2, "predicted NOCS")):
        err = np.concatenate([np.linalg.norm(F(r[k][r[4]]) - r[3][r[4]], axis=1) for r in rows])
        print(f"{col}: mean error vs GT {err.mean():.3f} over {len(rows)} views")
    img = np.concatenate([np.concatenate([rgb, nocs_to_rgb8(in_frame(F, t), m),
                                          nocs_to_rgb8(in_frame(F, p), m), nocs_to_rgb8(gt, m)], 1)
                          for rgb, t, p, gt, m in rows], 0)
    files.write_png(args.out, img)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    guard.run(main)
