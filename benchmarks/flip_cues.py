"""Which look of a car makes a model read its rear as its front (a diagnosis of flips).

    python benchmarks/flip_cues.py [--model car] [--instances 24] [--views 20] [--seed 9201]
        [--style sedan] [--factors proportions,paint,lamps[,scene,signage,floor]] [--randomize none]
        [--out DIR] [--json out.json]

The shipped car flips the rear views of light sedans and a light crossover on the real
turntable photos (docs/RESULTS.md, sessions 13 to 23). This renders the same sedans of the
first generator (`--randomize none`, or the stages given) with one cue of a real car
changed at a time, and measures the model on each variant as `benchmarks/real_photos.py
--synth` does (mask IoU; `draco pose`'s azimuth against the rendered camera: within 30
deg, flips > 150 deg, median; also the flips among rear views, true azimuth within 60 deg
of 180, and among the other views):

- proportions: `long-trunk` moves the greenhouse forward by 0.06-0.12 of the length
  (`synth.car.vary_proportions`), so the hood (0.32-0.40 of the length in the generator's
  sedans) and the trunk (0.03-0.24) overlap as on real sedans (a Lincoln Town Car's trunk
  is about as long as its hood);
- paint: `white` paints the body white (sRGB 0.88), as the flipped real cars are;
- lamps: `unlit` gives headlights a grey lens without light and taillights no glow, as a
  parked car in a photo; the first generator lights every headlight.
- scene: `studio` makes every view's scene the randomized generator's studio (its
  backdrop, floor and light; with `--randomize` holding scene and background), as the
  turntable photos are; needs those stages.
- floor: `edge` ends the ground plane in a sharp circle 0.6-1.2 of the car's diagonal
  around it (a turntable's far edge, seen above the hood and trunk) instead of fading it
  into the backdrop; `edge-white` also lights every studio backdrop to a bright white
  (mean WHITE_WALL), as the turntable photos' wall is over their grey floor; needs the
  scene stage.
- signage: `large` puts the signage stage's lettering in every studio, street and
  airport view, dark grey, 10-18 deg tall, standing around the height of the object's
  centre (the turntable photos' backdrop name behind the roof); needs that stage.

Every factor is drawn from its own stream, so the variants of an instance share shape,
camera path, background and everything else. Ground truth is read here for measurement.
"""
from __future__ import annotations

import argparse
import contextlib
import itertools
import json
import tempfile
from unittest import mock
from dataclasses import replace
from pathlib import Path

import numpy as np

from draco_cli.synth import backgrounds, car, scene, shading, signage
from draco_cli.synth.generate import RenderSettings, parse_stages, render_dataset
from draco_cli.synth.shading import BODY, HEADLIGHT, TAILLIGHT
import guard
import real_photos

FACTORS = {"proportions": ("as drawn", "long-trunk"), "paint": ("as drawn", "white"),
           "lamps": ("as drawn", "unlit"), "scene": ("as drawn", "studio"),
           "signage": ("as drawn", "large"), "floor": ("as drawn", "edge", "edge-white")}
FLOOR_EDGE = (0.6, 1.2)      # the turntable's radius, in diagonals of the car
WHITE_WALL = 0.9             # mean sRGB of the edge-white variant's studio backdrop
# The large signage: share, letter height, baselines (deg; signage.py's meanings), grey.
LARGE_SIGNS = {"SIGNED_SHARE": 1.0, "LETTER_DEG": (10.0, 18.0), "ANCHOR_DEG": (0.0, 6.0),
               "BASELINE_DEG": (-4.0, 4.0)}
LARGE_SIGN_GREY = 0.3
LONG_TRUNK = (0.06, 0.12)    # greenhouse shift of the long-trunk variant (the upper half of
                             # the proportions stage's range)
WHITE = 0.88 ** 2.2          # linear albedo of the white paint (paint.NEUTRALS' white)


def _factor_rng(params: dict, name: str) -> np.random.Generator:
    """A stream per instance and factor, independent of the render's own draws."""
    key = int(round(params["width"] * 1e6))      # the instance's first draw: its identity
    return np.random.default_rng([key, sum(map(ord, name))])


@contextlib.contextmanager
def _patched(variant: dict, style: str):
    """Meanwhile, the generator's draws wrapped so that instances take the variant's look.
    Every wrapper calls the function it replaces first, so the render's streams take the
    same draws in every variant."""
    sample_params, sample_appearance = car.sample_params, shading.sample_appearance
    choose_weighted, sample_scene = scene.choose_weighted, scene.sample_scene
    studio_background, sign_colour = backgrounds.studio_background, signage.sign_colour

    def params(rng, style_=None):
        p = sample_params(rng, style)
        if variant["proportions"] == "long-trunk":
            p = car.vary_proportions(_factor_rng(p, "proportions"), p, shift=LONG_TRUNK)
        return p

    def appearance(rng, category, surface_points, diagonal):
        app = sample_appearance(rng, category, surface_points, diagonal)
        albedo, emissive = app.albedo.copy(), app.emissive.copy()
        if variant["paint"] == "white":
            same = np.all(np.isclose(albedo, albedo[BODY]), axis=1)
            albedo[same] = WHITE
        if variant["lamps"] == "unlit":
            albedo[HEADLIGHT] = 0.35
            emissive[HEADLIGHT] = emissive[TAILLIGHT] = 0.0
        return replace(app, albedo=albedo.astype(np.float32),
                       emissive=emissive.astype(np.float32))

    def studio_kind(rng, table):
        kind = choose_weighted(rng, table)
        return "studio" if "studio" in dict(table) else kind

    def scene_with_edge(rng, category, vertices, photo_crop):
        sc, light = sample_scene(rng, category, vertices, photo_crop)
        if sc.ground is not None:
            d = float(np.linalg.norm(vertices.max(0) - vertices.min(0)))
            own = np.random.default_rng([int(round(sc.ground.tile_size * 1e6)), 11])
            sc = replace(sc, ground=replace(sc.ground, edge=float(own.uniform(*FLOOR_EDGE) * d)))
        return sc, light

    def white_studio(rng, width, height, floor=None):
        img = studio_background(rng, width, height, floor)
        return np.clip(img * (WHITE_WALL / max(float(img.mean()), 1e-3)), 0, 1
                       ).astype(np.float32)

    def sign_grey(rng):
        sign_colour(rng)
        return np.full(3, LARGE_SIGN_GREY, np.float32)

    swaps = [(car, "sample_params", params), (shading, "sample_appearance", appearance)]
    if variant["scene"] == "studio":
        swaps.append((scene, "choose_weighted", studio_kind))
    if variant["floor"] != "as drawn":
        swaps.append((scene, "sample_scene", scene_with_edge))
    if variant["floor"] == "edge-white":
        swaps.append((backgrounds, "studio_background", white_studio))
    if variant["signage"] == "large":
        swaps += [(signage, k, v) for k, v in LARGE_SIGNS.items()]
        swaps.append((signage, "sign_colour", sign_grey))
    with contextlib.ExitStack() as stack:
        for module, name, value in swaps:
            stack.enter_context(mock.patch.object(module, name, value))
        yield

def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="car")
    ap.add_argument("--instances", type=int, default=24)
    ap.add_argument("--views", type=int, default=20)
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--seed", type=int, default=9201)
    ap.add_argument("--style", default="sedan", choices=car.STYLES)
    ap.add_argument("--out", default=None, help="keep the renders here (default: a temp dir)")
    ap.add_argument("--json", dest="json_path", default=None)
    ap.add_argument("--factors", default="proportions,paint,lamps",
                    help="the factors to vary (the others stay as drawn; scene needs "
                         "--randomize with scene and background, signage with signage)")
    ap.add_argument("--randomize", default="none",
                    help="draco render's stages for every variant (default: the first "
                         "generator; paint would repaint the white variant)")
    ap.add_argument("--threads", type=int, default=0)
    args = ap.parse_args()
    stages = parse_stages(args.randomize)
    varied = args.factors.split(",")
    if not set(varied) <= set(FACTORS):
        guard.fail(f"--factors: expected some of {', '.join(FACTORS)}")
    opts = argparse.Namespace(threads=args.threads, flip=None, grabcut=None, isolate=None,
                              refine=False, margin=None, dy=None, synth_every=1,
                              synth_split=None)
    runners = {"car": real_photos.Runner(args.model, opts)}
    root = Path(args.out or tempfile.mkdtemp(prefix="flip-cues-"))
    results = {}
    if "scene" in varied and not {"scene", "background"} <= set(stages):
        guard.fail("--factors scene: needs --randomize with scene and background")
    if "floor" in varied and "scene" not in stages:
        guard.fail("--factors floor: needs --randomize with scene")
    if "signage" in varied and "signage" not in stages:
        guard.fail("--factors signage: needs --randomize with signage")
    print(f"| {' | '.join(FACTORS)} | views | mask IoU | az within 30 | flips | median az | "
          "flips among rear views | among the others |\n" + "|---" * (len(FACTORS) + 7) + "|")
    for values in itertools.product(*(v if k in varied else v[:1]
                                      for k, v in FACTORS.items())):
        variant = dict(zip(FACTORS, values))
        name = "-".join(v.replace(" ", "") for v in values)
        with _patched(variant, args.style):      # workers=1: the patch is this process's
            render_dataset(RenderSettings("car", args.instances, args.views, args.size,
                                          args.size, args.seed, randomize=stages),
                           root / name, workers=1, overwrite=True)
        _, r = real_photos.synth(root / name, runners, opts)
        err = np.array([rec["az_error"] for rec in r["records"]])
        rear = np.array([abs(real_photos.wrap(rec["az_true"] - 180)) <= 60
                         for rec in r["records"]], bool)
        flipped = np.isfinite(err) & (err > 150)
        r["rear_flips"] = float(flipped[rear].mean()) if rear.any() else 0.0
        r["other_flips"] = float(flipped[~rear].mean()) if (~rear).any() else 0.0
        r["rear_views"] = int(rear.sum())
        results[name] = {**variant, **{k: v for k, v in r.items() if k != "records"}}
        print(f"| {' | '.join(values)} | {r['n']} | {r['mask_iou']:.3f} | "
              f"{r['az_within_30']:.0%} | {r['flips']:.0%} | {r['az_median']:.1f} deg | "
              f"{r['rear_flips']:.0%} of {rear.sum()} | {r['other_flips']:.0%} of "
              f"{(~rear).sum()} |", flush=True)
    if args.json_path:
        Path(args.json_path).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    guard.run(main)
