"""The paint stage of domain randomization: the colours real vehicles wear, and lamps as
they look unlit in a photo.

The first generator paints a quarter of its cars white, silver, grey or black and the
rest in saturated hues, while paint makers' yearly surveys put those four near 80 % of
the cars sold. It also draws every headlight near-white and self-lit and every taillight
dark red, so a light car's bright rear can pass for a front. Here a car's body is
achromatic in AUTO_NEUTRAL of instances, in the surveys' proportions, and its lamps vary:
clear or smoked headlight lenses, mostly unlit, and taillights in any red from dark to
bright. Airliners are mostly white: AIRPLANE_WHITE of the fuselages are.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from .shading import BODY, HEADLIGHT, TAILLIGHT, Appearance, _random_color

AUTO_NEUTRAL = 0.75
# (sRGB grey level, share among the achromatic cars): white, silver, grey, black.
NEUTRALS = ((0.88, 0.40), (0.68, 0.15), (0.42, 0.20), (0.07, 0.25))
AIRPLANE_WHITE = 0.6


def neutral_paint(rng: np.random.Generator) -> np.ndarray:
    """(3,) linear RGB of a white, silver, grey or black paint, with a slight cast."""
    levels, shares = zip(*NEUTRALS)
    level = levels[rng.choice(len(levels), p=np.array(shares) / sum(shares))]
    cast = 1 + rng.uniform(-0.03, 0.03, 3)           # warm whites, blue-ish silvers
    return np.clip(level * rng.uniform(0.94, 1.04) * cast, 0, 1) ** 2.2


def repaint(rng: np.random.Generator, category: str, app: Appearance) -> Appearance:
    """app with the body colour (and a car's lamps) drawn from the paint stage's stream rng;
    every other choice of the instance is kept."""
    albedo, emissive = app.albedo.copy(), app.emissive.copy()
    # Parts painted in the body colour (a car's accents, an airplane's body-coloured wings
    # or engines) follow it.
    same = np.all(np.isclose(albedo, albedo[BODY]), axis=1)
    if category == "car":
        albedo[same] = neutral_paint(rng) if rng.random() < AUTO_NEUTRAL else _random_color(rng)
        albedo[HEADLIGHT] = np.full(3, rng.uniform(0.25, 0.9)) * [1.0, 1.0, 0.95]
        emissive[HEADLIGHT] = rng.uniform(0.3, 0.7) if rng.random() < 0.25 else 0.0
        albedo[TAILLIGHT] = [rng.uniform(0.35, 0.95), rng.uniform(0.0, 0.06),
                             rng.uniform(0.0, 0.05)]
        emissive[TAILLIGHT] = rng.uniform(0.0, 0.4)
    else:
        white = np.full(3, rng.uniform(0.85, 0.96) ** 2.2)
        albedo[same] = white if rng.random() < AIRPLANE_WHITE else _random_color(rng)
    return replace(app, albedo=albedo.astype(np.float32), emissive=emissive.astype(np.float32))
