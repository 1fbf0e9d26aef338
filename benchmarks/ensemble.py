"""Test-time ensembles: several exported models averaged, measured by the usual tools.

    python benchmarks/ensemble.py --members M1,M2[,...] [--mask-weights 1,1]
        [--nocs-weights 1,1] real_photos ARGS...     # benchmarks/real_photos.py ARGS
    python benchmarks/ensemble.py --members ... draco evaluate ARGS...

M1 is the ensemble's face: its card (input size, RANSAC distance, GrabCut band, mirror
averaging) is the one used, and the tool's own model argument must name it. Every other
member gets M1's letterboxed input resized to its own card's input size (area), and its
outputs are resized back (bilinear). Mask probability and depth are weighted means
(mask weights, NOCS weights); NOCS is weighted by each member's weight times its mask
probability, as in mirror averaging (runtime.mirror_average), so a member that does not
see the object does not drag the NOCS toward its background. A weight of 0 leaves that
member out of that output. An experiment (session 21): nothing in draco_cli uses it.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

from draco_cli import runtime
import guard

_Model = runtime.Model


def _resize(a: np.ndarray, w: int, h: int, interpolation: int) -> np.ndarray:
    """(N, C, H, W) -> (N, C, h, w)."""
    return np.stack([np.atleast_3d(cv2.resize(x.transpose(1, 2, 0), (w, h),
                                              interpolation=interpolation)).transpose(2, 0, 1)
                     for x in a]).astype(np.float32)


def ensemble_class(others: list[str], mask_w: np.ndarray, nocs_w: np.ndarray) -> type:
    """A runtime.Model whose network is the weighted ensemble of itself and others."""

    class Ensemble(_Model):
        def __init__(self, model="car", threads=0, flip=None, grabcut=None, isolate=None):
            super().__init__(model, threads, flip, grabcut, isolate)
            self.others = [_Model(m, threads, flip, grabcut) for m in others]

        def _session_run(self, x: np.ndarray) -> list[np.ndarray]:
            h, w = x.shape[2:]
            outs = [super()._session_run(x)]
            for o in self.others:
                ow, oh = o.size
                same = (ow, oh) == (w, h)
                y = o._session_run(x if same else _resize(x, ow, oh, cv2.INTER_AREA))
                outs.append(y if same else [_resize(a, w, h, cv2.INTER_LINEAR) for a in y])
            mask = sum(a * o[1] for a, o in zip(mask_w, outs))
            depth = sum(a * o[0] for a, o in zip(nocs_w, outs))
            weight = [a * o[1] for a, o in zip(nocs_w, outs)]
            nocs = sum(q * o[2] for q, o in zip(weight, outs)) / np.maximum(sum(weight), 1e-6)
            return [depth.astype(np.float32), mask.astype(np.float32), nocs.astype(np.float32)]

    return Ensemble


def _weights(text: str | None, k: int, what: str) -> np.ndarray:
    w = np.ones(k) if text is None else np.array([float(v) for v in text.split(",")])
    if len(w) != k or (w < 0).any() or w.sum() <= 0:
        guard.fail(f"--{what}: {k} weights >= 0, not all 0, expected")
    return w / w.sum()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--members", required=True, help="comma list of models, the face first")
    ap.add_argument("--mask-weights", default=None)
    ap.add_argument("--nocs-weights", default=None, help="NOCS and depth weights")
    ap.add_argument("tool", choices=["real_photos", "draco"])
    ap.add_argument("args", nargs=argparse.REMAINDER)
    a = ap.parse_args()
    members = a.members.split(",")
    runtime.Model = ensemble_class(members[1:], _weights(a.mask_weights, len(members), "mask-weights"),
                                   _weights(a.nocs_weights, len(members), "nocs-weights"))
    sys.argv = [a.tool] + a.args
    if a.tool == "real_photos":
        sys.path.insert(0, str(Path(__file__).parent))
        import real_photos

        real_photos.Model = runtime.Model
        real_photos.main()
    else:
        from draco_cli.cli.app import run

        sys.exit(run())


if __name__ == "__main__":
    guard.run(main)
