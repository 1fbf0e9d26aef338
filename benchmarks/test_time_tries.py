"""Test-time variants of the car model on the real-photo dev set (docs/RESULTS.md, session 15).

    python benchmarks/test_time_tries.py --data ../shared/realdev --shifts 0,0:0,-21:0,-10:0,10:0,21
    python benchmarks/test_time_tries.py --data ../shared/realdev --scale 0.85
    python benchmarks/test_time_tries.py --data ../shared/realdev --also runs/car-ctrl-s2/m.onnx

Each run prints the carvana and wild/car figures of benchmarks/real_photos.py (its own
functions, the model card's runtime options) for one variant of the runtime:

- --shifts dx,dy:...: the network's maps averaged over several placements of the photo
  in the letterboxed input (offsets in input pixels from the centred placement, clamped
  so the photo stays inside): depth and mask averaged, NOCS weighted by mask;
- --scale s: the photo letterboxed into s times the input and centred (the object
  smaller than the runtime shows it);
- --also M (repeatable): the maps averaged with other networks' on the same input.

No variant is part of the runtime: none helped (the table in RESULTS).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import real_photos as rp  # noqa: E402

from draco_cli.letterbox import Letterbox  # noqa: E402
from draco_cli.runtime import Model, mirror_average  # noqa: E402
import guard  # noqa: E402


def average_maps(depth, mask, nocs):
    """Maps of several passes (K, ...) as one: depth (K, 1, h, w) and mask averaged, nocs
    (K, 3, h, w) weighted by each pass's mask probability."""
    weight = np.maximum(mask.sum(0), 1e-6)
    return depth.mean(0), mask.mean(0), ((mask * nocs).sum(0) / weight).astype(np.float32)


class Variant(Model):
    """The runtime's Model with test-time variants switched on: placements (shifts),
    a smaller letterbox (scale), other networks averaged in (others)."""

    def __init__(self, model: str, threads: int, shifts: list[tuple[int, int]],
                 scale: float, others: list[Model]):
        super().__init__(model, threads)
        self.shifts, self.scale, self.others = shifts, scale, others

    def _letterbox(self, img):
        W, H = self.size
        fit = Letterbox.fit(img.shape[1], img.shape[0], round(W * self.scale),
                            round(H * self.scale))
        nw, nh = fit.inner
        box = Letterbox(fit.sx, fit.sy, (W - nw) // 2, (H - nh) // 2, fit.inner,
                        fit.input_size, (W, H))
        return box.forward(img), box

    def _session_run(self, x):
        outs = [super()._session_run(x)] + [o._session_run(x) for o in self.others]
        return list(average_maps(*(np.stack([o[k] for o in outs]) for k in range(3))))

    def _infer(self, inputs, batch):
        if self.shifts == [(0, 0)]:
            return super()._infer(inputs, batch)
        results = []
        for x0, box in inputs:
            h, w = x0.shape[:2]
            nw, nh = box.inner
            photo = x0[box.oy:box.oy + nh, box.ox:box.ox + nw]
            offsets = sorted({(min(max(box.ox + dx, 0), w - nw), min(max(box.oy + dy, 0), h - nh))
                              for dx, dy in self.shifts})
            xs = np.zeros((len(offsets),) + x0.shape, x0.dtype)
            for k, (ox, oy) in enumerate(offsets):
                xs[k, oy:oy + nh, ox:ox + nw] = photo
            x = xs.transpose(0, 3, 1, 2).astype(np.float32)
            outs = self._session_run(np.concatenate([x, x[..., ::-1]]) if self.flip else x)
            if self.flip:
                outs = mirror_average(*(o[:len(x)] for o in outs), *(o[len(x):] for o in outs))
            # Each pass's maps moved back to the centred placement, then averaged.
            back = [np.zeros((len(x), o.shape[1], h, w), np.float32) for o in outs]
            for k, (ox, oy) in enumerate(offsets):
                for b, o in zip(back, outs):
                    b[k, :, box.oy:box.oy + nh, box.ox:box.ox + nw] = o[k, :, oy:oy + nh,
                                                                         ox:ox + nw]
            depth, mask, nocs = average_maps(*back)
            results.append({"depth": depth[0], "mask": mask[0],
                            "nocs": nocs.transpose(1, 2, 0), "box": box})
        return results


def parse_shifts(text: str) -> list[tuple[int, int]]:
    return [tuple(int(v) for v in p.split(",")) for p in text.split(":")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True, help="folder laid out as ../shared/realdev")
    ap.add_argument("--model", default="car")
    ap.add_argument("--shifts", type=parse_shifts, default=[(0, 0)],
                    help="placements dx,dy:dx,dy:... (input pixels from the centred one)")
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--also", action="append", default=[], help="another model to average")
    ap.add_argument("--threads", type=int, default=0)
    args = ap.parse_args()
    # The other networks give raw maps: the card's mirror averaging and snap apply once,
    # to the average.
    others = [Model(m, args.threads, flip=False, grabcut=False) for m in args.also]
    net = Variant(args.model, args.threads, args.shifts, args.scale, others)
    run = rp.Runner.__new__(rp.Runner)
    run.net, run.refine, run.margin, run.dy = net, False, None, None
    root = Path(args.data)
    r = rp.carvana(root / "carvana", run, 0)
    w = rp.masks_only(root / "wild" / "car", run)
    print(f"carvana mask IoU {r['mask_iou']:.4f}, az within 30 deg {100 * r['az_within_30']:.1f} %, "
          f"flips {100 * r['flips']:.1f} %, median {r['az_median']:.1f} deg; "
          f"wild/car mask IoU {w['mask_iou']:.4f}")


if __name__ == "__main__":
    guard.run(main)
