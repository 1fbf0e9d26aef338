"""Backgrounds: real photos shipped inside scikit-image's wheel, and procedural ones.

The paper composites renders over COCO photos; COCO cannot be fetched here,
so we use the photos scikit-image bundles (all of them load offline; the
ones it only names and would download are left out) with random crops,
flips and colour shifts, mixed with procedural gradients, noise and shapes.
"""
from __future__ import annotations

import importlib.util
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np

# Photos that scikit-image's wheel carries in its data folder (the ones it
# only names and would download are left out; "cat" is "chelsea" again;
# page.png makes libpng warn about its colour profile on every load).
PHOTOS = ("astronaut.png", "brick.png", "camera.png", "chelsea.png", "coffee.png", "coins.png",
          "grass.png", "gravel.png", "hubble_deep_field.jpg", "ihc.png", "moon.png",
          "rocket.jpg", "clock_motion.png", "motorcycle_left.png", "text.png")

PHOTO_FRACTION = 0.7


class MissingBackgrounds(RuntimeError):
    pass


def photo_folder() -> Path:
    """scikit-image's data folder, found without importing scikit-image."""
    spec = importlib.util.find_spec("skimage")
    if spec is None or not spec.submodule_search_locations:
        raise MissingBackgrounds(
            "draco render needs scikit-image for its photo backgrounds: "
            "pip install 'draco[synth]'")
    return Path(list(spec.submodule_search_locations)[0]) / "data"


@lru_cache(maxsize=1)
def photos() -> tuple[np.ndarray, ...]:
    """The bundled photos as (H, W, 3) uint8 RGB (grayscale ones replicated).

    Decoded with OpenCV straight from the files: going through
    skimage.data's loaders costs about 0.6 s more per worker process.
    """
    folder = photo_folder()
    out = []
    for name in PHOTOS:
        img = cv2.imread(str(folder / name), cv2.IMREAD_COLOR)
        if img is None:
            raise MissingBackgrounds(f"{folder / name}: background photo missing or unreadable "
                                     f"(scikit-image installation incomplete?)")
        out.append(np.ascontiguousarray(img[..., ::-1]))
    return tuple(out)


@lru_cache(maxsize=4)
def _pyramids(target: int) -> tuple[tuple[np.ndarray, ...], ...]:
    """Per photo, halvings down to about ``target`` pixels on the short side.

    A crop is then resized from the level just above its output size,
    which keeps INTER_AREA cheap without aliasing.
    """
    out = []
    for img in photos():
        levels = [img]
        while min(levels[-1].shape[:2]) // 2 >= target:
            levels.append(cv2.pyrDown(levels[-1]))
        out.append(tuple(levels))
    return tuple(out)


def photo_background(rng: np.random.Generator, width: int, height: int) -> np.ndarray:
    """A random crop of a bundled photo, flipped and colour shifted: (H, W, 3) float 0..1."""
    pyramids = _pyramids(max(16, max(width, height) // 2))
    levels = pyramids[rng.integers(len(pyramids))]
    h, w = levels[0].shape[:2]
    aspect = width / height
    scale = rng.uniform(0.35, 1.0)
    ch = max(8.0, min(h, w / aspect) * scale)
    cw = max(8.0, min(w, ch * aspect))
    fy, fx = rng.random(2)
    k = 0  # the smallest level on which the crop still has >= the output's pixels
    while k + 1 < len(levels) and cw / 2 ** (k + 1) >= width and ch / 2 ** (k + 1) >= height:
        k += 1
    img = levels[k]
    s = 2 ** k
    c_h, c_w = max(1, int(ch / s)), max(1, int(cw / s))
    y0 = int(fy * (img.shape[0] - c_h))
    x0 = int(fx * (img.shape[1] - c_w))
    crop = img[y0:y0 + c_h, x0:x0 + c_w]
    if rng.random() < 0.5:
        crop = crop[:, ::-1]
    out = cv2.resize(np.ascontiguousarray(crop), (width, height), interpolation=cv2.INTER_AREA)
    # Saturation, per-channel gain and brightness as one colour matrix.
    gain = rng.uniform(0.75, 1.25, 3) * rng.uniform(0.7, 1.2)
    sat = rng.uniform(0.5, 1.3)
    mix = sat * np.eye(3) + (1 - sat) / 3.0
    M = np.concatenate([gain[:, None] * mix / 255.0,
                        np.full((3, 1), rng.uniform(-0.05, 0.05))], 1)
    return np.clip(cv2.transform(out.astype(np.float32), M.astype(np.float32)), 0, 1)


def procedural_background(rng: np.random.Generator, width: int, height: int) -> np.ndarray:
    """Gradient + blurred noise + a few random shapes: (H, W, 3) float 0..1."""
    c0, c1 = rng.random(3), rng.random(3)
    ang = rng.uniform(0, 2 * np.pi)
    # Gradient and noise at 1/8 resolution, then one smooth upsampling.
    gh, gw = max(2, height // 8), max(2, width // 8)
    yy, xx = np.mgrid[0:gh, 0:gw].astype(np.float32)
    t = np.cos(ang) * xx / gw + np.sin(ang) * yy / gh
    t = (t - t.min()) / max(np.ptp(t), 1e-6)
    low = c0[None, None] * (1 - t[..., None]) + c1[None, None] * t[..., None]
    low = low * 0.7 + rng.random((gh, gw, 3)) * 0.3
    img = cv2.resize(low.astype(np.float32), (width, height), interpolation=cv2.INTER_LINEAR)
    canvas = (np.clip(img, 0, 1) * 255).astype(np.uint8)
    for _ in range(int(rng.integers(2, 9))):
        color = tuple(int(v) for v in rng.integers(0, 256, 3))
        x, y = int(rng.integers(0, width)), int(rng.integers(0, height))
        size = int(rng.integers(max(2, width // 16), max(3, width // 3)))
        if rng.random() < 0.5:
            cv2.rectangle(canvas, (x, y), (x + size, y + int(size * rng.uniform(0.3, 2))),
                          color, -1, lineType=cv2.LINE_AA)
        else:
            cv2.circle(canvas, (x, y), size // 2, color, -1, lineType=cv2.LINE_AA)
    return canvas.astype(np.float32) / 255.0


def background(rng: np.random.Generator, width: int, height: int) -> np.ndarray:
    """One background, a photo with probability PHOTO_FRACTION: (H, W, 3) float 0..1."""
    if rng.random() < PHOTO_FRACTION:
        return photo_background(rng, width, height)
    return procedural_background(rng, width, height)
