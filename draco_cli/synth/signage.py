"""Signage: lettering and plaques on the wall behind the object.

Real studio and street photos have structure at the object's own height right
behind it: a dealer's name across the backdrop, shop signs, posters. On the
turntable photos of ../shared/realdev the car model joined the backdrop's
lettering to the roof (docs/RESULTS.md, "Session 14"); the generator's
backdrops were smooth gradients and facades whose only structure was window
grids. This stage paints large letters and plaques on the wall, placed in
(azimuth, elevation) around the horizon so that they follow the camera's
pitch and roll like a wall would, and so that they often cross the object's
silhouette. Drawn on the background only: the object and its ground truth
stay as they are, and reflections (synth/scene.py) mirror the lettering.
"""
from __future__ import annotations

import cv2
import numpy as np

SIGNED_SHARE = 0.6                # studio / street / airport views with signage
SCENES = ("studio", "street", "airport")
LETTER_DEG = (3.0, 14.0)          # letter height, degrees of elevation
BASELINE_DEG = (-4.0, 12.0)       # where the letters stand above the horizon
ANCHOR_DEG = (-3.0, 8.0)          # or above the direction to the object's centre
FONTS = (cv2.FONT_HERSHEY_SIMPLEX, cv2.FONT_HERSHEY_DUPLEX, cv2.FONT_HERSHEY_COMPLEX,
         cv2.FONT_HERSHEY_TRIPLEX)
ALPHABET = np.array(list("ABCDEFGHIJKLMNOPRSTUVWXYZ0123456789"))
SUPERSAMPLE = 2.0                 # canvas pixels per image pixel (per radian: 2 f)
MAX_CHART = 4096                  # the canvas's longest side, pixels


def sign_colour(rng: np.random.Generator) -> np.ndarray:
    """(3,) sRGB colour of a sign: half brand colours (saturated), half greys."""
    if rng.random() < 0.5:
        hsv = np.uint8([[[rng.integers(0, 180), rng.integers(150, 256), rng.integers(90, 256)]]])
        return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0, 0].astype(np.float32) / 255
    return np.full(3, rng.uniform(0.05, 0.95), np.float32)


def _rgb8(c: np.ndarray) -> tuple[int, int, int]:
    """(3,) float colour -> the 8-bit tuple OpenCV draws with (the canvas is RGB)."""
    return tuple(int(round(255 * float(v))) for v in c)


def wall_coordinates(el: np.ndarray, az: np.ndarray, focal: float
                     ) -> tuple[np.ndarray, np.ndarray, tuple[int, int], float]:
    """Canvas coordinates of each pixel's viewing direction on a wall chart.

    el, az (H, W) radians (backgrounds.view_directions); focal: the image's focal length in
    pixels. The chart spans the view's directions with azimuth measured from the image
    centre's (so it never wraps) and growing to the image's right, at chart_resolution
    pixels per radian, elevation up.
    Returns map_x, map_y (H, W) float32 for cv2.remap, the chart's (width, height) and
    its pixels per radian; the chart's origin is (the view's least azimuth, its
    greatest elevation).
    """
    h, w = el.shape
    dz = (az - az[h // 2, w // 2] + np.pi) % (2 * np.pi) - np.pi
    dz *= np.sign(dz[h // 2, -1] - dz[h // 2, 0]) or 1.0   # left to right, so text reads
    ppr = chart_resolution(el, dz, focal)
    x = (dz - dz.min()) * ppr
    y = (el.max() - el) * ppr
    size = (int(np.ceil(x.max())) + 2, int(np.ceil(y.max())) + 2)
    return x.astype(np.float32), y.astype(np.float32), size, ppr


def chart_resolution(el: np.ndarray, dz: np.ndarray, focal: float) -> float:
    """Chart pixels per radian: SUPERSAMPLE * focal, less where the chart would pass
    MAX_CHART pixels on a side (large renders; views near the zenith span every azimuth)."""
    span = max(float(np.ptp(el)), float(np.ptp(dz)), 1e-6)
    return min(SUPERSAMPLE * focal, MAX_CHART / span)


def add_signage(rng: np.random.Generator, bg: np.ndarray, el: np.ndarray, az: np.ndarray,
                focal: float, anchor: float) -> np.ndarray:
    """bg (H, W, 3) float sRGB with one to three signs painted on the wall behind.

    el, az (H, W): each pixel's viewing direction (radians); focal in pixels; anchor:
    the elevation (radians) of the direction to the object's centre. A sign is a word
    of 2 to 9 letters, in one colour or split in two (as a brand name often is),
    sometimes on a plaque, its letters LETTER_DEG tall; its baseline BASELINE_DEG above
    the horizon, or (half the signs) ANCHOR_DEG above the object's centre, so that it
    runs behind the object's upper half as a backdrop's lettering does behind a car's
    roof; horizontally anywhere it overlaps the view.
    """
    map_x, map_y, (cw, ch), ppr = wall_coordinates(el, az, focal)
    top = float(el.max())
    colour = np.zeros((ch, cw, 3), np.uint8)      # putText draws on 8-bit images only
    alpha = np.zeros((ch, cw), np.uint8)
    for _ in range(int(rng.integers(1, 4))):
        word = "".join(rng.choice(ALPHABET, int(rng.integers(2, 10))))
        font = int(FONTS[rng.integers(len(FONTS))])
        height = np.radians(rng.uniform(*LETTER_DEG)) * ppr
        scale = height / cv2.getTextSize("H", font, 1.0, 1)[0][1]
        thick = max(1, int(round(height * rng.uniform(0.08, 0.22))))
        (tw, th), _ = cv2.getTextSize(word, font, scale, thick)
        base = rng.uniform(*ANCHOR_DEG) + np.degrees(anchor) if rng.random() < 0.5 \
            else rng.uniform(*BASELINE_DEG)
        base_y = int(round((top - np.radians(base)) * ppr))
        x0 = int(rng.uniform(-0.8 * tw, max(1.0, cw - 0.2 * tw)))
        if rng.random() < 0.3:   # a plaque behind the letters
            pad = int(0.3 * th) + 1
            corners = (x0 - pad, base_y - th - pad), (x0 + tw + pad, base_y + pad)
            cv2.rectangle(colour, *corners, _rgb8(sign_colour(rng)), -1)
            cv2.rectangle(alpha, *corners, 255, -1)
        split = int(rng.integers(1, len(word))) if rng.random() < 0.3 and len(word) > 2 else 0
        first, rest = sign_colour(rng), sign_colour(rng)
        parts = [(word[:split], first), (word[split:], rest)] if split else [(word, first)]
        x = x0
        for text, c in parts:
            cv2.putText(colour, text, (x, base_y), font, scale, _rgb8(c), thick, cv2.LINE_AA)
            cv2.putText(alpha, text, (x, base_y), font, scale, 255, thick, cv2.LINE_AA)
            x += cv2.getTextSize(text, font, scale, thick)[0][0]
    a = cv2.remap(alpha.astype(np.float32) / 255, map_x, map_y, cv2.INTER_LINEAR,
                  borderValue=0.0)[..., None]
    c = cv2.remap(colour.astype(np.float32) / 255, map_x, map_y, cv2.INTER_LINEAR,
                  borderValue=(0.0, 0.0, 0.0))
    # putText's anti-aliasing blends colour into the canvas's zeros; divide it back out.
    c = c / np.maximum(a, 1e-3)
    return np.clip(bg * (1 - a) + c * a, 0, 1).astype(np.float32)
