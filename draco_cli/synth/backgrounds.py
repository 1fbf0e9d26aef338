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

# The rest of the wheel's images, for the randomized generator only (adding
# them to PHOTOS would change what the first generator's seeds render).
EXTRA_PHOTOS = ("cell.png", "chessboard_RGB.png", "color.png", "horse.png", "logo.png",
                "microaneurysms.png", "motorcycle_right.png", "phantom.png", "retina.jpg")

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
    for name in PHOTOS + EXTRA_PHOTOS:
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


def photo_background(rng: np.random.Generator, width: int, height: int,
                     pool: int = len(PHOTOS)) -> np.ndarray:
    """A random crop of a bundled photo, flipped and colour shifted: (H, W, 3) float 0..1.

    pool: draw from the first ``pool`` photos (the first generator's 15 by default).
    """
    pyramids = _pyramids(max(16, max(width, height) // 2))
    levels = pyramids[rng.integers(min(pool, len(pyramids)))]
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


# ---------------------------------------------------------------- randomized generator
# Scene-aware backgrounds: what surrounds an object in the photos users bring.
# sky, street and studio are functions of each pixel's viewing direction
# (elevation above the horizon, azimuth), so the horizon sits where the
# camera's pose puts it, roll and pitch included.
ALL_PHOTOS = len(PHOTOS) + len(EXTRA_PHOTOS)


_LAST_DIRECTIONS: dict = {}   # the latest view's directions (one view asks up to 3 times)


def view_directions(K: np.ndarray, T_world_cam: np.ndarray, width: int, height: int
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Elevation and azimuth (H, W) in radians of each pixel's world viewing ray.

    A view's street background, the sky under it and the signage stage all ask for the
    same view's directions: the latest view's are kept (read-only) and given again."""
    from ..geometry.camera import pixel_grid, pixel_rays

    key = (np.asarray(K, np.float64).tobytes(), np.asarray(T_world_cam, np.float64).tobytes(),
           width, height)
    if key not in _LAST_DIRECTIONS:
        d = pixel_rays(K, T_world_cam, pixel_grid(width, height))[..., 3:]
        d = (d / np.linalg.norm(d, axis=-1, keepdims=True)).astype(np.float32)
        out = np.arcsin(np.clip(d[..., 1], -1, 1)), np.arctan2(d[..., 0], d[..., 2])
        for a in out:
            a.flags.writeable = False
        _LAST_DIRECTIONS.clear()
        _LAST_DIRECTIONS[key] = out
    return _LAST_DIRECTIONS[key]


def _low_noise(rng: np.random.Generator, width: int, height: int, cells: int) -> np.ndarray:
    """(H, W) smooth noise in [0, 1] from a cells x cells random grid."""
    grid = rng.random((cells, cells)).astype(np.float32)
    return cv2.resize(grid, (width, height), interpolation=cv2.INTER_CUBIC).clip(0, 1)


def sky_background(rng: np.random.Generator, K: np.ndarray, T_world_cam: np.ndarray,
                   width: int, height: int) -> np.ndarray:
    """Clear, hazy or overcast sky with clouds; distant land below the horizon."""
    el, _ = view_directions(K, T_world_cam, width, height)
    kind = rng.random()
    if kind < 0.6:     # clear: deep blue zenith, pale horizon
        zenith = np.array([0.18, 0.38, 0.75]) * rng.uniform(0.7, 1.2)
        horizon = np.array([0.7, 0.8, 0.92]) * rng.uniform(0.85, 1.1)
    elif kind < 0.85:  # overcast grey
        zenith = np.full(3, rng.uniform(0.5, 0.8))
        horizon = zenith * rng.uniform(1.0, 1.2)
    else:              # evening: warm horizon
        zenith = np.array([0.25, 0.3, 0.55]) * rng.uniform(0.6, 1.0)
        horizon = np.array([0.95, 0.7, 0.45]) * rng.uniform(0.8, 1.0)
    s = np.clip(el / (np.pi / 2), 0, 1)[..., None] ** rng.uniform(0.35, 0.7)
    img = horizon * (1 - s) + zenith * s
    cover = rng.uniform(0, 0.8)
    if cover > 0.1:    # clouds: soft thresholded noise, brighter than the sky
        n = 0.6 * _low_noise(rng, width, height, int(rng.integers(3, 9))) \
            + 0.4 * _low_noise(rng, width, height, int(rng.integers(10, 24)))
        c = np.clip((n - (1 - cover)) / 0.25, 0, 1)[..., None]
        img = img * (1 - c) + np.clip(horizon * rng.uniform(1.0, 1.3), 0, 1) * c
    land = np.array([0.3, 0.33, 0.25]) * rng.uniform(0.5, 1.2, 3)
    below = np.clip(-el * 30, 0, 1)[..., None]   # a sharp but anti-aliased horizon
    return np.clip(img * (1 - below) + land * below, 0, 1).astype(np.float32)


def studio_background(rng: np.random.Generator, width: int, height: int,
                      floor: np.ndarray | None = None) -> np.ndarray:
    """A seamless studio backdrop, lit from the front: smooth gradient and falloff.

    floor (3,) the floor's sRGB colour, which the backdrop matches roughly.
    """
    base = floor * rng.uniform(0.9, 1.4) if floor is not None else np.full(3, rng.uniform(
        0.1, 0.95)) * rng.uniform(0.95, 1.05, 3)
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    cx, cy = rng.uniform(0.3, 0.7) * width, rng.uniform(0.2, 0.6) * height
    r2 = ((xx - cx) ** 2 + (yy - cy) ** 2) / (max(width, height) ** 2)
    fall = 1 - rng.uniform(0.1, 0.5) * r2
    return np.clip(base[None, None] * fall[..., None], 0, 1).astype(np.float32)


def street_background(rng: np.random.Generator, K: np.ndarray, T_world_cam: np.ndarray,
                      width: int, height: int) -> np.ndarray:
    """Buildings with window grids and trees around the horizon, sky above, road below."""
    el, az = view_directions(K, T_world_cam, width, height)
    img = sky_background(rng, K, T_world_cam, width, height)
    n = int(rng.integers(16, 60))                       # facades around the horizon
    top = np.radians(rng.uniform(2, 35, n))
    kinds = rng.random(n)
    colours = rng.uniform(0.15, 0.85, (n, 3)) * rng.uniform(0.6, 1.0, (n, 1))
    cols = colours.copy()
    cols[kinds < 0.2] = np.array([0.12, 0.25, 0.08]) * rng.uniform(0.6, 1.4, (int((kinds < 0.2
                                                                                   ).sum()), 1))
    b = ((az + np.pi) / (2 * np.pi) * n).astype(np.int64) % n
    on = (el >= 0) & (el < top[b])
    wall = cols[b]
    # Windows: a lattice in (azimuth, elevation), darker (or lit) than the wall.
    pitch_az, pitch_el = np.radians(rng.uniform(0.8, 3.0)), np.radians(rng.uniform(0.8, 3.0))
    win = (np.mod(az, pitch_az) < 0.55 * pitch_az) & (np.mod(el, pitch_el) < 0.5 * pitch_el)
    win &= (kinds[b] >= 0.2)
    wall = np.where(win[..., None], wall * rng.uniform(0.2, 0.6) + rng.uniform(0, 0.15), wall)
    tex = 0.85 + 0.3 * _low_noise(rng, width, height, 20)[..., None]
    img = np.where(on[..., None], wall * tex, img)
    road = np.full(3, rng.uniform(0.15, 0.45)) * (0.9 + 0.2 * _low_noise(rng, width, height, 16)
                                                   )[..., None]
    return np.clip(np.where((el < 0)[..., None], road, img), 0, 1).astype(np.float32)


def texture_background(rng: np.random.Generator, width: int, height: int) -> np.ndarray:
    """A procedural texture: checker, stripes, cells or multi-octave noise, in random colours."""
    c0, c1 = rng.random(3), rng.random(3)
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    ang = rng.uniform(0, np.pi)
    u = np.cos(ang) * xx + np.sin(ang) * yy
    v = -np.sin(ang) * xx + np.cos(ang) * yy
    period = rng.uniform(4, 40) * width / 128
    kind = rng.integers(4)
    if kind == 0:
        t = ((np.floor(u / period) + np.floor(v / period)) % 2).astype(np.float32)
    elif kind == 1:
        t = 0.5 + 0.5 * np.sign(np.sin(2 * np.pi * u / period)).astype(np.float32)
    elif kind == 2:   # cells: distance to random seeds
        pts = np.zeros((height, width), np.uint8)
        k = int(rng.integers(5, 60))
        pts[rng.integers(0, height, k), rng.integers(0, width, k)] = 1
        dist = cv2.distanceTransform(1 - pts, cv2.DIST_L2, 3)
        t = np.clip(dist / (dist.max() + 1e-6), 0, 1)
    else:
        t = sum(_low_noise(rng, width, height, c) * w for c, w in ((4, 0.5), (12, 0.3), (40, 0.2)))
    t = cv2.GaussianBlur(t.astype(np.float32), (0, 0), 0.6)
    return np.clip(c0 * (1 - t[..., None]) + c1 * t[..., None], 0, 1).astype(np.float32)


def mosaic_background(rng: np.random.Generator, width: int, height: int) -> np.ndarray:
    """Two to four photo crops joined along random straight lines."""
    out = photo_background(rng, width, height, ALL_PHOTOS)
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    for _ in range(int(rng.integers(1, 4))):
        other = photo_background(rng, width, height, ALL_PHOTOS)
        ang = rng.uniform(0, 2 * np.pi)
        off = rng.uniform(-0.3, 0.3) * width
        side = (np.cos(ang) * (xx - width / 2) + np.sin(ang) * (yy - height / 2)) > off
        out = np.where(side[..., None], other, out)
    return out


def photo_crop(rng: np.random.Generator, size: int = 48) -> np.ndarray:
    """A small random photo crop (size, size, 3) sRGB float, e.g. to texture a ground."""
    return photo_background(rng, size, size, ALL_PHOTOS)


def scene_background(rng: np.random.Generator, kind: str, K: np.ndarray,
                     T_world_cam: np.ndarray, width: int, height: int,
                     floor: np.ndarray | None = None) -> np.ndarray:
    """One background for a view of a scene of type ``kind`` (synth/scene.py SCENE_TYPES).

    Mostly what that scene type looks like, with a share of anything else so
    that no background kind becomes a cue for the category.
    """
    r = rng.random()
    if r < 0.2:   # anything: photos of all kinds, mosaics, textures, the old procedural ones
        kind = str(rng.choice(["photo", "abstract", "sky", "street", "studio"]))
    if kind == "sky":
        return sky_background(rng, K, T_world_cam, width, height)
    if kind in ("street", "airport"):
        return street_background(rng, K, T_world_cam, width, height)
    if kind == "studio":
        return studio_background(rng, width, height, floor)
    if kind == "photo":
        return (photo_background(rng, width, height, ALL_PHOTOS) if rng.random() < 0.75
                else mosaic_background(rng, width, height))
    return (texture_background(rng, width, height) if rng.random() < 0.6
            else procedural_background(rng, width, height))
