"""Finding the object first: the square crop around a first-pass mask, and pasting back.

The shipped models learned their objects centred and at one scale: on
DRACO-Synth views the box of the model's own mask spans a median 75 % (car)
and 51 % (airplane) of the frame. A photo where the object is small, off
centre or fills the frame is outside what they saw. A second pass on a
square crop centred on the first pass's mask, with a margin that gives that
framing back, puts the object where the network expects it.

Pure functions of boxes and arrays; the runtime (draco_cli.runtime) runs the
passes. A box is (x, y, w, h) in pixels: x, y the top-left pixel, the box
covering columns x .. x + w - 1 and rows y .. y + h - 1; a crop box may
extend past the photo (negative x, y, or beyond its size).
"""
from __future__ import annotations

import numpy as np

from .errors import DracoError

Box = tuple[int, int, int, int]


class BoxError(DracoError):
    """A --box or --crop that is not x,y,w,h, or does not fit its photo."""

# The framing the crop gives back, measured on the box of the shipped model's own
# first-pass mask over the 150 DRACO-Synth views of the example instances (seeds 4242 /
# 4243; medians): the box's longer side spans 0.75 (car) and 0.51 (airplane) of the frame,
# its centre sits 0.062 and 0.047 of the frame below the frame's centre. Centring the box
# instead costs the car 0.03 of synthetic mask IoU (an 8-pixel shift of a 128 frame).
# Each side of the square gets margin * (the box's longer side), so that the box fills
# 1 / (1 + 2 margin) of the crop: 0.75 -> 0.17, 0.51 -> 0.48 (the airplane's mask misses
# thin wing tips, so its box is smaller than the airplane). A model card's
# refine.margin / refine.dy override; other categories get the DEFAULT_ ones.
MARGIN = {"car": 0.17, "airplane": 0.48}
DY = {"car": 0.062, "airplane": 0.047}
DEFAULT_MARGIN, DEFAULT_DY = 0.2, 0.0
# The crop is at least this fraction of the photo's longer side: a zoom of 10x past the
# whole-photo letterbox is already far beyond what a first-pass mask can place reliably.
MIN_SIDE_FRACTION = 0.1
# Where the card decides (no --refine / --no-refine), a found object whose crop would zoom
# the photo less than this (its longer side over the crop's side) keeps the first pass: it
# is already framed as in training. 0 = always crop; a card's refine.min_zoom overrides
# (chosen on val).
MIN_ZOOM = 0.0
# Whether the crop pass runs by default is each model card's choice (test_time.refine,
# made on val; docs/RESULTS.md): off for cards without it.
REFINE_HELP = ("Find the object first: a first pass on the whole photo, then a second on a "
               "square crop around the largest blob of its mask, pasted back at the photo's "
               "size (outside the crop: no object). Default: the model card's choice "
               "(test_time.refine, for objects whose crop zooms the photo at least "
               "refine.min_zoom; made on val); --refine crops every object found.")
BOX_HELP = ("x,y,w,h: the object's box in the photo (pixels); the second pass runs on the "
            "square crop around it, without the first pass.")


def largest_component(mask: np.ndarray) -> np.ndarray:
    """The largest 8-connected component of mask (H, W) bool, as (H, W) bool (all False
    when mask is empty). Ties go to the component met first in raster order."""
    import cv2   # here, so that the CLI modules importing this one keep --help fast

    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8),
                                                           connectivity=8)
    if n < 2:
        return np.zeros(mask.shape, bool)
    k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return labels == k


def mask_box(mask: np.ndarray) -> Box | None:
    """Bounding box (x, y, w, h) of the largest connected component of mask (H, W) bool;
    None when mask is empty. Stray blobs elsewhere in the photo do not widen it."""
    comp = largest_component(mask)
    if not comp.any():
        return None
    ys, xs = np.nonzero(comp)
    return int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1), int(ys.max() - ys.min() + 1)


def square_crop(box: Box, margin: float, min_side: int = 1, dy: float = 0.0) -> Box:
    """The square crop (x0, y0, s, s) around box (x, y, w, h).

    s = max(round(max(w, h) * (1 + 2 * margin)), min_side): the box's longer side
    plus margin times it on each side. The box is centred in integers,
    x0 = x + (w - s) // 2, y0 = y + (h - s) // 2 - round(dy * s) (floor division:
    an odd leftover pixel goes left / up), so that the box's centre sits dy * s below the
    crop's centre. The square is not moved to stay inside the photo, since the
    object must sit where the network expects it: where the square extends past
    the photo, cut_out pads with zeros.
    """
    x, y, w, h = box
    if w <= 0 or h <= 0:
        raise ValueError(f"box {box}: width and height must be positive")
    s = max(int(round(max(w, h) * (1 + 2 * margin))), int(min_side), 1)
    return x + (w - s) // 2, y + (h - s) // 2 - int(round(dy * s)), s, s


def _overlap(box: Box, width: int, height: int) -> tuple[slice, slice, slice, slice] | None:
    """(rows, cols) slices of the photo (height, width) inside box and the same pixels'
    (rows, cols) slices inside the box; None when they do not overlap."""
    x, y, w, h = box
    x1, y1 = max(x, 0), max(y, 0)
    x2, y2 = min(x + w, width), min(y + h, height)
    if x2 <= x1 or y2 <= y1:
        return None
    return (slice(y1, y2), slice(x1, x2), slice(y1 - y, y2 - y), slice(x1 - x, x2 - x))


def cut_out(img: np.ndarray, box: Box) -> np.ndarray:
    """The box (x, y, w, h) of img (H, W[, C]) as an (h, w[, C]) array of img's dtype.

    Pixels of the box outside the photo are 0, as the letterbox pads: replicated
    border pixels would paint streaks that the network could read as object.
    """
    x, y, w, h = box
    out = np.zeros((h, w) + img.shape[2:], img.dtype)
    o = _overlap(box, img.shape[1], img.shape[0])
    if o is not None:
        out[o[2], o[3]] = img[o[0], o[1]]
    return out


def paste(crop: np.ndarray, box: Box, width: int, height: int) -> np.ndarray:
    """Inverse of cut_out: crop (h, w[, C]), the map of box (x, y, w, h), placed into a
    (height, width[, C]) array that is 0 outside the box; the crop's parts past the
    photo are dropped."""
    x, y, w, h = box
    if crop.shape[:2] != (h, w):
        raise ValueError(f"crop is {crop.shape[1]}x{crop.shape[0]}, box {box} is {w}x{h}")
    out = np.zeros((height, width) + crop.shape[2:], crop.dtype)
    o = _overlap(box, width, height)
    if o is not None:
        out[o[0], o[1]] = crop[o[2], o[3]]
    return out


def parse_box(text: str, option: str = "--box") -> Box:
    """'x,y,w,h' (integers) -> (x, y, w, h); BoxError with a one-line message."""
    try:
        x, y, w, h = (int(v) for v in text.split(","))
    except ValueError:
        raise BoxError(f"{option}: expected x,y,w,h (integers), got {text!r}") from None
    if w <= 0 or h <= 0 or x < 0 or y < 0:
        raise BoxError(f"{option}: width and height must be positive, x and y >= 0: {text!r}")
    return x, y, w, h


def resolve_refine(refine: bool | None, box: Box | None) -> bool | None:
    """The --refine/--no-refine flag (None: not given, the model card's choice) checked
    with --box, and returned. A box always runs the crop pass; BoxError when --no-refine
    was given with it."""
    if box is not None and refine is False:
        raise BoxError("--box runs the crop pass that --no-refine turns off; give one of them")
    return refine


def check_inside(box: Box, width: int, height: int, option: str = "--box") -> None:
    """BoxError unless box (x, y, w, h) lies inside a width x height photo."""
    x, y, w, h = box
    if x + w > width or y + h > height:
        raise BoxError(f"{option} {x},{y},{w},{h} lies outside the {width}x{height} image")
