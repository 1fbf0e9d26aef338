"""One similarity between two NOCS frames: the fit, its pairs, and the fit over a split.

A network's canonical frame is a rotation (possibly a reflection) and scale
of the ground truth's (docs/CONVENTIONS.md); evaluation, training's
validation and the export fit it once over a whole split from corresponding
(predicted, true) NOCS values. Geometry only: no model, no torch.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..conventions import valid_nocs
from .pose import umeyama

PAIRS_PER_VIEW = 256    # pairs each view adds to a split's fit (the split's views weigh alike)


@dataclass
class Similarity:
    """p -> s * R @ p + t on points (N, 3); R may be a reflection."""

    s: float
    R: np.ndarray
    t: np.ndarray

    def __call__(self, p: np.ndarray) -> np.ndarray:
        return self.s * p @ self.R.T + self.t

    def to_json(self) -> dict:
        return {"s": float(self.s), "R": self.R.tolist(), "t": self.t.tolist(),
                "reflection": bool(np.linalg.det(self.R) < 0)}


def fit_similarity(src: np.ndarray, dst: np.ndarray, allow_reflection: bool = True
                   ) -> Similarity:
    """Least-squares similarity (Umeyama) carrying src (N, 3) onto dst (N, 3)."""
    s, R, t = umeyama(src, dst, allow_reflection=allow_reflection)
    return Similarity(s, R, t)


def sample_pairs(pred_nocs, pred_mask, gt_nocs, gt_mask, n: int, rng) -> tuple[np.ndarray,
                                                                                np.ndarray]:
    """Up to n corresponding (pred, gt) NOCS values (n, 3) inside both masks.

    pred_nocs, gt_nocs (H, W, 3); pred_mask, gt_mask (H, W) bool; rng a numpy Generator.
    """
    both = pred_mask & gt_mask & valid_nocs(gt_nocs)
    idx = np.flatnonzero(both)
    if len(idx) > n:
        idx = rng.choice(idx, n, replace=False)
    return pred_nocs.reshape(-1, 3)[idx].astype(np.float64), gt_nocs.reshape(-1, 3)[idx]


class FrameFit:
    """The one frame similarity over many views: add() each view, then fit().

    Every view adds up to PAIRS_PER_VIEW pairs drawn with rng, in the order
    the views come (so a run is reproducible from its seed).
    """

    def __init__(self, rng: np.random.Generator, per_view: int = PAIRS_PER_VIEW):
        self.rng, self.per_view = rng, per_view
        self.src: list[np.ndarray] = []
        self.dst: list[np.ndarray] = []

    def add(self, pred_nocs, pred_mask, gt_nocs, gt_mask) -> None:
        """One view: NOCS maps (H, W, 3) and masks (H, W) bool."""
        a, b = sample_pairs(pred_nocs, pred_mask, gt_nocs, gt_mask, self.per_view, self.rng)
        self.src.append(a)
        self.dst.append(b)

    def __len__(self) -> int:
        """Views added."""
        return len(self.src)

    def pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """All (pred, gt) pairs (N, 3) so far."""
        return np.concatenate(self.src), np.concatenate(self.dst)

    def fit(self) -> Similarity:
        return fit_similarity(*self.pairs())
