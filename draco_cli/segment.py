"""The network's mask snapped to the photo's colours with GrabCut (Rother et al. 2004).

The mask decoder learned the generator's habits besides the object (docs/RESULTS.md,
"Snapping the mask to the photo"): on photos it misses thin parts and adds blobs.
GrabCut fits one colour model (Gaussian mixtures) to the object and one to the
background, seeded by the network's confident pixels, and cuts along the photo's
own edges between them; the network decides where the object is, the photo where
its border runs.
"""
from __future__ import annotations

import cv2
import numpy as np

from .conventions import GRABCUT_SIDE, MASK_THRESHOLD

SIDE = GRABCUT_SIDE  # GrabCut runs with the photo's longer side at this many pixels, or
                     # more (up to a card's max_side) where the photo has more
ITERATIONS = 3       # GrabCut's estimate-and-cut rounds
MIN_SEEDS = 20       # pixels each side needs for its colour model (at SIDE)
PAD = 0.15           # window=True: the non-background seeds' box, padded by this
                     # fraction of its longer side (+4 px) on every side
DEFAULT_BAND = {"sure_bg": 0.1, "sure_fg": 0.9}   # a card may choose its own (on val)


def trimap(prob: np.ndarray, sure_bg: float, sure_fg: float) -> np.ndarray:
    """GrabCut's seed labels (H, W) uint8 from a mask probability map (H, W).

    Below sure_bg: background (fixed); above sure_fg: object (fixed); between, the
    probable side of MASK_THRESHOLD, which GrabCut may change.
    """
    seeds = np.where(prob > MASK_THRESHOLD, cv2.GC_PR_FGD, cv2.GC_PR_BGD).astype(np.uint8)
    seeds[prob > sure_fg] = cv2.GC_FGD
    seeds[prob < sure_bg] = cv2.GC_BGD
    return seeds


def grabcut_foreground(image: np.ndarray, prob: np.ndarray,
                       sure_bg: float = DEFAULT_BAND["sure_bg"],
                       sure_fg: float = DEFAULT_BAND["sure_fg"], side: int = SIDE,
                       iterations: int = ITERATIONS, window: bool | str = False,
                       relative: bool = False, max_side: int | None = None,
                       fill_holes: bool | str = False, large: dict | None = None) -> np.ndarray:
    """The object's pixels (H, W) bool: the mask prob (H, W) snapped to image (H, W, 3).

    image: RGB, float in [0, 1] or uint8. GrabCut runs at the longer side `side`
    (its cost grows with the pixels; the network's mask is coarser than that
    anyway) and its labels are resized back. Where either side has too few pixels
    to fit a colour model (an empty mask, an object that fills the photo), the
    network's own foreground is returned. Deterministic: OpenCV's random state
    (GrabCut's k-means start) is seeded on every call. window: cut only inside
    window_box of the pixels not fixed as background (the rest stays background):
    about half the time on a car photo, but a little lower val mask IoU, so off
    (docs/RESULTS.md, session 11); "large": only where the photo is cut above `side`
    (max_side), where it did not lower val mask IoU (session 34). relative: the band and
    the 0.5 threshold are read as fractions of the photo's highest probability, so a
    network unsure everywhere (an airliner from below whose mask never passes 0.77)
    still seeds its most confident pixels as the object (session 19). max_side: a photo larger than
    `side` is cut at its own resolution up to this longer side (working_side), where its
    edges are sharper than the network's mask (docs/RESULTS.md, session 34). fill_holes:
    take the cut's holes into the object (filled); "large": only where the photo is cut
    above `side`. large: {"sure_bg", "sure_fg", "iterations"} (any of them) that replace
    the arguments where the photo is cut above `side` (session 35); the 128-px renders every
    other choice was made on are cut without them.
    """
    H, W = prob.shape
    own = prob > MASK_THRESHOLD
    cut_side = working_side(max(H, W), side, max_side)
    if large and cut_side > side:
        sure_bg, sure_fg = large.get("sure_bg", sure_bg), large.get("sure_fg", sure_fg)
        iterations = large.get("iterations", iterations)
    scale = cut_side / max(H, W)
    w, h = max(1, round(W * scale)), max(1, round(H * scale))
    rgb = image if image.dtype == np.uint8 else (np.clip(image, 0, 1) * 255 + 0.5).astype(np.uint8)
    small = cv2.resize(np.ascontiguousarray(rgb[..., :3]), (w, h), interpolation=cv2.INTER_AREA)
    small_prob = cv2.resize(prob.astype(np.float32), (w, h), interpolation=cv2.INTER_AREA)
    if relative and small_prob.max() > 0:
        small_prob = small_prob / small_prob.max()
    seeds = trimap(small_prob, sure_bg, sure_fg)
    fg = (seeds == cv2.GC_FGD) | (seeds == cv2.GC_PR_FGD)
    if fg.sum() < MIN_SEEDS or (~fg).sum() < MIN_SEEDS:
        return own
    if window is True or (window == "large" and cut_side > side):
        y0, y1, x0, x1 = window_box(seeds != cv2.GC_BGD)
    else:
        y0, y1, x0, x1 = 0, h, 0, w
    labels = np.ascontiguousarray(seeds[y0:y1, x0:x1])
    if (labels == cv2.GC_BGD).sum() < MIN_SEEDS:      # the window is (nearly) the photo
        y0, y1, x0, x1, labels = 0, h, 0, w, seeds
    cv2.setRNGSeed(0)
    models = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
    cv2.grabCut(np.ascontiguousarray(small[y0:y1, x0:x1]), labels, None, *models, iterations,
                cv2.GC_INIT_WITH_MASK)
    cut = np.zeros((h, w), np.float32)
    cut[y0:y1, x0:x1] = (labels == cv2.GC_FGD) | (labels == cv2.GC_PR_FGD)
    snapped = cv2.resize(cut, (W, H), interpolation=cv2.INTER_LINEAR) > 0.5
    return filled(snapped) if fill_holes is True or (
        fill_holes == "large" and cut_side > side) else snapped


def working_side(longer: int, side: int = SIDE, max_side: int | None = None) -> int:
    """GrabCut's working longer side for a photo whose longer side is `longer`: `side`,
    or the photo's own up to max_side where it is larger (None: always `side`)."""
    return side if max_side is None else max(side, min(longer, max_side))


def window_box(free: np.ndarray, pad: float = PAD) -> tuple[int, int, int, int]:
    """Rows y0:y1 and columns x0:x1 of a window around the True pixels of free
    (h, w): their box, padded by pad of its longer side + 4 px, inside the image
    (the whole image when free has none)."""
    ys, xs = np.nonzero(free)
    h, w = free.shape
    if not len(ys):
        return 0, h, 0, w
    m = round(pad * max(np.ptp(ys) + 1, np.ptp(xs) + 1)) + 4
    return (int(max(0, ys.min() - m)), int(min(h, ys.max() + 1 + m)),
            int(max(0, xs.min() - m)), int(min(w, xs.max() + 1 + m)))


def filled(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool: mask (H, W) bool with its holes taken in, the background pieces
    (4-connected, the complement of an 8-connected object) that touch no image border.
    A car's outline has no holes; a snapped mask does where GrabCut lets a window go."""
    free = (~mask).astype(np.uint8)
    _, pieces = cv2.connectedComponents(free, connectivity=4)
    rim = np.unique(np.concatenate([pieces[0], pieces[-1], pieces[:, 0], pieces[:, -1]]))
    return mask | (free.astype(bool) & ~np.isin(pieces, rim))


def widened(mask: np.ndarray, radius: int) -> np.ndarray:
    """(H, W) bool: the pixels within ``radius`` pixels (a disc) of mask (H, W) bool."""
    if radius < 0:
        raise ValueError(f"radius {radius}: must be >= 0")
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    return cv2.dilate(mask.astype(np.uint8), disc).astype(bool)


def isolated(first: np.ndarray, second: np.ndarray, radius: int) -> np.ndarray:
    """(H, W) bool: the pixels of first (H, W) bool within ``radius`` pixels of second
    (H, W) bool, the foreground a pass on the photo greyed outside first found. Regions
    the second pass let go are dropped; the outline stays first's."""
    return first & widened(second, radius)
