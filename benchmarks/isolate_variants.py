"""The isolating pass's variants on the real photos (a diagnosis; users get `--isolate`).

    python benchmarks/isolate_variants.py [--variant mask|maps|front] [--keep N] [--passes N]
        -- [benchmarks/real_photos.py's arguments]

Runs benchmarks/real_photos.py with --isolate and, for that run only:

- --variant mask: the pass as the runtime runs it for a model not trained for it (the
  first pass's maps; its foreground kept within --keep pixels of the second's);
  --variant maps: the second pass's depth, mask and NOCS replace the first's, as for a
  model trained with `draco train --isolate`, whatever the card says; the photo is kept
  within --keep pixels of the first foreground (0: greyed right at its edge);
  --variant front: the maps' pass decides only front from back: where its pose's
  azimuth is more than --front-deg (default 90) from the first pass's, the first
  pass's pose is turned half a turn about the object's up axis (front_from); the mask
  and all else as maps;
- --keep N: that radius in network pixels (runtime.ISOLATION_KEEP; default: the
  runtime's);
- --passes N: the pass run N times, each on the last one's foreground;
- --backdrop: what replaces the photo outside what is kept: grey (the runtime's,
  ISOLATION_GREY); wall-flat: above the kept region's middle row its median colour (the
  wall's structure gone, its tone kept; background_cues.py's wall-flat through the
  first pass's foreground instead of the true mask), below it the photo; flat: all of it
  its median colour;
- --second-model M: the isolating pass run by model M (e.g. one trained with
  `draco train --isolate`), the first pass by real_photos.py's model.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
from contextlib import ExitStack
from pathlib import Path
from unittest import mock

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import guard  # noqa: E402


HALF_TURN = np.diag([-1.0, 1.0, -1.0])      # half a turn about the object's +y (up)


def front_from(p, q, deg: float):
    """Pose p (a geometry.pose.Pose) turned half a turn about the object's up axis where
    the azimuth of pose q is more than deg away from its own (q: which way is front)."""
    import real_photos

    if abs(float(real_photos.wrap(real_photos.azimuth(p.R) - real_photos.azimuth(q.R)))) > deg:
        return dataclasses.replace(p, R=p.R @ HALF_TURN)
    return p


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variant", choices=("mask", "maps", "front"), default="mask")
    ap.add_argument("--keep", type=int, default=None)
    ap.add_argument("--passes", type=int, default=1)
    ap.add_argument("--backdrop", choices=("grey", "wall-flat", "flat"), default="grey")
    ap.add_argument("--second-model", default=None)
    ap.add_argument("--front-deg", type=float, default=90.0)
    ap.add_argument("rest", nargs=argparse.REMAINDER,
                    help="-- then benchmarks/real_photos.py's arguments")
    args = ap.parse_args()
    if args.keep is not None and args.keep < 0:
        guard.fail(f"--keep {args.keep}: must be at least 0")
    if args.passes < 1:
        guard.fail(f"--passes {args.passes}: must be at least 1")
    rest = args.rest[1:] if args.rest[:1] == ["--"] else args.rest
    import draco_cli.runtime as rt
    import real_photos

    one_pass, grey = rt.Model._isolated, rt.isolation_backdrop
    set_isolate = rt.Model.set_isolate

    second = rt.Model(args.second_model) if args.second_model else None

    def isolated(self, img, out, focal):
        if second is not None:      # the first pass is done: its network's work lent out
            self._infer = second._infer
        first = out
        try:
            for _ in range(args.passes):
                out = one_pass(self, img, out, focal)
        finally:
            self.__dict__.pop("_infer", None)
        if args.variant != "front":
            return out
        kept = rt.Maps(first.depth, first.mask, first.nocs, crop=first.crop,
                       snapped=out.foreground)
        kept.second = out          # read by pose below
        return kept

    runner_pose = real_photos.Runner.pose

    def pose(self, maps, K):
        p = runner_pose(self, maps, K)
        other = getattr(maps, "second", None)
        q = runner_pose(self, other, K) if p is not None and other is not None else None
        return p if q is None else front_from(p, q, args.front_deg)

    def set_isolate_as_trained(self, isolate):
        set_isolate(self, isolate)
        self.isolation_trained = args.variant != "mask"

    def backdrop(img, keep):
        out = img.astype(np.float32)
        if args.backdrop == "grey" or keep.all():
            return grey(img, keep)
        replace = ~keep
        if args.backdrop == "wall-flat":
            rows = np.flatnonzero(keep.any(axis=1))
            replace &= (np.arange(keep.shape[0]) < (rows[0] + rows[-1]) // 2)[:, None]
        if replace.any():
            out[replace] = np.median(out[replace], axis=0)
        return out

    with ExitStack() as stack:
        stack.enter_context(mock.patch.object(rt, "isolation_backdrop", backdrop))
        stack.enter_context(mock.patch.object(real_photos.Runner, "pose", pose))
        stack.enter_context(mock.patch.object(rt.Model, "_isolated", isolated))
        stack.enter_context(mock.patch.object(rt.Model, "set_isolate",
                                              set_isolate_as_trained))
        if args.keep is not None:
            stack.enter_context(mock.patch.object(rt, "ISOLATION_KEEP", args.keep))
        with mock.patch.object(sys, "argv", ["real_photos.py", *rest, "--isolate"]):
            real_photos.main()


if __name__ == "__main__":
    guard.run(main)
