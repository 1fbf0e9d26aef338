"""Camera randomization: what a real camera does to the picture.

Exposure and white balance (per instance, as a photo session shares its
settings, with a little per-view drift), vignetting, defocus and motion
blur, sensor noise and JPEG compression. Applied to the final RGB only: the
mask, depth and NOCS stay the geometric truth.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np


# sRGB <-> linear by table lookup: two powers of a whole image were most of this stage.
_TO_LINEAR = ((np.arange(256, dtype=np.float64) / 255) ** 2.2).astype(np.float32)
_STEPS = 1 << 14    # linear values are quantised to 14 bits before the display lookup


@lru_cache(maxsize=8)
def _display_table(gamma: float) -> np.ndarray:
    """(_STEPS,) float32 display values; gamma is fixed per instance, so built once per instance
    rather than per view (16,384 powers)."""
    return (np.linspace(0, 1, _STEPS) ** (1 / (2.2 * gamma))).astype(np.float32)


def _to_display(lin: np.ndarray, gamma: float) -> np.ndarray:
    """Linear (..., 3) float -> display float in [0, 1] with exponent 1 / (2.2 gamma)."""
    # np.take: the same gather as indexing, about twice as fast on a whole image.
    return np.take(_display_table(gamma),
                   (np.clip(lin, 0, 1) * (_STEPS - 1) + 0.5).astype(np.int32))


@lru_cache(maxsize=4)
def _radius2(h: int, w: int) -> np.ndarray:
    """(H, W) float32 squared distance from the image centre over that of the corners' sum
    of half sides (the vignetting profile; read-only, shared by the views of that size)."""
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    r2 = ((xx - (w - 1) / 2) ** 2 + (yy - (h - 1) / 2) ** 2) / ((w / 2) ** 2 + (h / 2) ** 2)
    r2.flags.writeable = False
    return r2


@dataclass(frozen=True)
class CameraLook:
    """Per-instance settings: exposure gain, white-balance gains (3,), gamma."""

    gain: float
    white: tuple[float, float, float]
    gamma: float


def sample_look(rng: np.random.Generator) -> CameraLook:
    white = np.exp(rng.normal(0, 0.06, 3))
    return CameraLook(float(np.exp(rng.normal(0, 0.25))), tuple(float(v) for v in white / white[1]),
                      float(rng.uniform(0.85, 1.15)))


def capture(rng: np.random.Generator, rgb: np.ndarray, look: CameraLook) -> np.ndarray:
    """One view (H, W, 3) uint8 as a camera with ``look`` would record it (uint8)."""
    h, w = rgb.shape[:2]
    gain = look.gain * np.exp(rng.normal(0, 0.05))
    gains = (gain * np.asarray(look.white, np.float32) * np.exp(rng.normal(0, 0.01, 3))
             ).astype(np.float32)
    # sRGB -> linear and the gains in one lookup of per-channel tables (the same float32
    # products as the table's value times the gain, without a pass over the image).
    lin = cv2.LUT(rgb, (_TO_LINEAR[:, None] * gains[None, :]).reshape(256, 1, 3))
    if rng.random() < 0.4:   # vignetting: darker corners
        lin *= (1 - rng.uniform(0.1, 0.5) * _radius2(h, w))[..., None]
    img = _to_display(lin, look.gamma)
    scale = w / 128
    r = rng.random()
    if r < 0.2:      # defocus
        img = cv2.GaussianBlur(img, (0, 0), rng.uniform(0.4, 1.3) * scale)
    elif r < 0.32:   # motion blur: a short line kernel
        n = int(rng.integers(3, 8) * scale) | 1
        k = np.zeros((n, n), np.float32)
        k[n // 2] = 1
        rot = cv2.getRotationMatrix2D(((n - 1) / 2, (n - 1) / 2), float(rng.uniform(0, 180)), 1)
        k = cv2.warpAffine(k, rot, (n, n))
        img = cv2.filter2D(img, -1, k / max(k.sum(), 1e-6), borderType=cv2.BORDER_REFLECT)
    if rng.random() < 0.6:   # sensor noise: read noise plus signal-dependent shot noise
        sigma = rng.uniform(0.003, 0.03)
        noise = rng.standard_normal(img.shape).astype(np.float32)
        img = img + noise * np.sqrt(sigma ** 2 + sigma * 0.5 * img)
    out = np.clip(img * 255 + 0.5, 0, 255).astype(np.uint8)
    if rng.random() < 0.5:
        ok, buf = cv2.imencode(".jpg", out[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY,
                                                        int(rng.integers(30, 95))])
        out = np.ascontiguousarray(cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1])
    return out
