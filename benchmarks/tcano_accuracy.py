"""How close N_depth (the stage-2 target) is to the GT NOCS, per T_cano mode.

    python benchmarks/tcano_accuracy.py --data data/car --c3dpo runs/car-c3dpo/c3dpo.pt \
        --checkpoint models/car-stage1.pt [--split val] [--modes instance,rigid,view]

For each depth source (the stage-1 network's, and ground truth) and mode,
N_depth of every view is compared with the GT NOCS after one similarity for
the whole split (reflection allowed; the learned frame is arbitrary): mean
and median point error in NOCS units (box diagonal 1), over 200 random
object pixels per view. Also prints how many views aligned and were skipped.
GT is read here for measurement only.
"""
from __future__ import annotations

import argparse

import numpy as np

from draco_cli import canon
from draco_cli.conventions import valid_nocs
from draco_cli.dataset import load_dataset, load_instance
from draco_cli.geometry.pose import umeyama
from draco_cli.train import c3dpo
from draco_cli.train import tcano
from draco_cli.train.export import load_checkpoint
import guard


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--c3dpo", required=True)
    ap.add_argument("--checkpoint", required=True, help="stage-1 checkpoint (its depth)")
    ap.add_argument("--split", default="val")
    ap.add_argument("--modes", default="instance,rigid,view")
    args = ap.parse_args()
    info = load_dataset(args.data)
    model, _ = c3dpo.load(args.c3dpo)
    net = load_checkpoint(args.checkpoint)[0]
    names = info.split(args.split)
    gt = {n: load_instance(info, n) for n in names}
    pred = {n: tcano.predict_depth(net, gt[n].rgb) for n in names}
    sources = {"network depth": lambda d: pred[d.name], "GT depth": lambda d: gt[d.name].depth}
    for label, depth_of in sources.items():
        for mode in args.modes.split(","):
            r = tcano.compute(info, names, model, depth_of, mode)
            rng = np.random.default_rng(0)
            src, dst = [], []
            for i, name in enumerate(names):
                d, dep = gt[name], depth_of(gt[name])
                for j in np.flatnonzero((r.instance == i) & r.valid):
                    v = int(r.view[j])
                    nd = canon.n_depth(r.M[j], dep[v], d.mask[v], d.K)
                    m = d.mask[v] & valid_nocs(d.nocs[v])
                    idx = rng.choice(m.sum(), min(200, m.sum()), replace=False)
                    src.append(nd[m][idx])
                    dst.append(d.nocs[v][m][idx])
            a, b = np.concatenate(src), np.concatenate(dst)
            s, R, t = umeyama(a, b, allow_reflection=True)
            err = np.linalg.norm(s * a @ R.T + t - b, axis=1)
            print(f"{label:13s} {mode:8s}: views aligned {r.stats['aligned']}/"
                  f"{r.stats['views']}, skipped {r.stats['skipped']}, error mean "
                  f"{err.mean():.4f} median {np.median(err):.4f} (frame scale {s:.3f}, "
                  f"reflection {np.linalg.det(R) < 0})", flush=True)


if __name__ == "__main__":
    guard.run(main)
