"""Occluders and distractors: shapes in front of the object and beside it.

Objects in photos are cut by posts, people, other cars and the frame's
edges. In a share of views one or two shapes (polygons, discs, bars, some
textured with photo crops) are drawn over the object's image box; the
pixels they cover leave the mask, the depth and the NOCS map, and keypoints
under them become invisible, so the ground truth still says what is seen.
Distractors are the same shapes drawn into the background, where they hide
nothing.
"""
from __future__ import annotations

import cv2
import numpy as np

OCCLUDED_SHARE = 0.3       # views with occluders
DISTRACTOR_SHARE = 0.3     # views with distractor shapes in the background
MAX_HIDDEN = 0.5           # an occluder never hides more than this share of the object


def _shape_alpha(rng: np.random.Generator, width: int, height: int, box: tuple[int, int, int, int]
                 ) -> np.ndarray:
    """(H, W) float32 coverage in [0, 1] of one random shape overlapping ``box``
    (x0, y0, x1, y1)."""
    x0, y0, x1, y1 = box
    bw, bh = max(x1 - x0, 4), max(y1 - y0, 4)
    cx, cy = rng.uniform(x0, x1), rng.uniform(y0, y1)
    size = rng.uniform(0.15, 0.5) * max(bw, bh)
    # Draw at 4x with anti-aliasing, then average down: smooth, exact edges.
    s = 4
    canvas = np.zeros((height * s, width * s), np.uint8)
    kind = rng.integers(3)
    if kind == 0:    # polygon
        n = int(rng.integers(3, 7))
        ang = np.sort(rng.uniform(0, 2 * np.pi, n))
        rad = size * rng.uniform(0.4, 1.0, n)
        pts = np.stack([cx + rad * np.cos(ang), cy + rad * np.sin(ang)], 1) * s
        cv2.fillPoly(canvas, [pts.astype(np.int32)], 255, lineType=cv2.LINE_AA)
    elif kind == 1:  # disc / ellipse
        axes = (int(size * s), int(size * s * rng.uniform(0.4, 1.0)))
        cv2.ellipse(canvas, (int(cx * s), int(cy * s)), axes, float(rng.uniform(0, 180)), 0, 360,
                    255, -1, lineType=cv2.LINE_AA)
    else:            # a post or bar crossing the frame
        half = max(1.0, rng.uniform(0.03, 0.12) * max(bw, bh)) * s
        ang = rng.uniform(-0.4, 0.4) + (0 if rng.random() < 0.7 else np.pi / 2)
        d = np.array([np.sin(ang), np.cos(ang)]) * 4 * max(width, height) * s
        c = np.array([cx, cy]) * s
        n = np.array([d[1], -d[0]]) / np.linalg.norm(d) * half
        pts = np.array([c - d - n, c + d - n, c + d + n, c - d + n])
        cv2.fillPoly(canvas, [pts.astype(np.int32)], 255, lineType=cv2.LINE_AA)
    return cv2.resize(canvas, (width, height), interpolation=cv2.INTER_AREA).astype(
        np.float32) / 255


def _fill(rng: np.random.Generator, width: int, height: int, photo) -> np.ndarray:
    """(H, W, 3) what a shape is painted with: flat shaded colour or a photo crop."""
    if rng.random() < 0.5:
        return photo(rng, width, height)
    c = rng.random(3).astype(np.float32)
    yy = np.linspace(rng.uniform(0.6, 1.0), rng.uniform(0.6, 1.2), height, dtype=np.float32)
    return np.clip(c[None, None] * yy[:, None, None], 0, 1) * np.ones((height, width, 1),
                                                                      np.float32)


def add_distractors(rng: np.random.Generator, background: np.ndarray, photo) -> np.ndarray:
    """The background (H, W, 3) float with 1-4 distractor shapes drawn into it."""
    h, w = background.shape[:2]
    out = background.copy()
    for _ in range(int(rng.integers(1, 5))):
        a = _shape_alpha(rng, w, h, (0, 0, w, h))[..., None]
        out = out * (1 - a) + _fill(rng, w, h, photo) * a
    return out


def occlude(rng: np.random.Generator, rgb: np.ndarray, mask: np.ndarray, photo
            ) -> tuple[np.ndarray, np.ndarray]:
    """Occluders over the object: new rgb (H, W, 3) uint8 and coverage (H, W) in [0, 1].

    mask (H, W) bool is the object's visible mask; the caller removes the
    covered pixels (coverage >= 0.5) from the ground truth.
    """
    h, w = mask.shape
    ys, xs = np.nonzero(mask)
    if not len(ys):
        return rgb, np.zeros((h, w), np.float32)
    box = (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)
    cover = np.zeros((h, w), np.float32)
    img = rgb.astype(np.float32) / 255
    for _ in range(int(rng.integers(1, 3))):
        a = _shape_alpha(rng, w, h, box)
        if ((np.maximum(cover, a) >= 0.5) & mask).sum() > MAX_HIDDEN * mask.sum():
            continue   # too much: keep the object mostly visible
        img = img * (1 - a[..., None]) + _fill(rng, w, h, photo) * a[..., None]
        cover = np.maximum(cover, a)
    return np.clip(img * 255 + 0.5, 0, 255).astype(np.uint8), cover
