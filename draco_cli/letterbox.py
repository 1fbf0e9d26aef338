"""The exact letterbox between a photo and a model's input (docs/CONVENTIONS.md).

Kept apart from the runtime so that export-time calibration (train.ortgraph)
prepares images as the runtime does without importing it.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass
class Letterbox:
    """Resize by (sx, sy) and pad to the model's input at integer offsets (ox, oy).

    With pixel centres at integers, an input pixel p lands at model pixel
    m = sx * (p + 0.5) - 0.5 + ox (and likewise in y); cv2.resize follows the
    same convention, so forward and backward are exact inverses.
    """

    sx: float
    sy: float
    ox: int
    oy: int
    inner: tuple[int, int]       # (w, h) of the resized image inside the model input
    input_size: tuple[int, int]  # (W, H) of the image given
    model_size: tuple[int, int]  # (W, H) of the network input

    @classmethod
    def fit(cls, width: int, height: int, model_w: int, model_h: int) -> "Letterbox":
        s = min(model_w / width, model_h / height)
        nw, nh = max(1, min(model_w, round(width * s))), max(1, min(model_h, round(height * s)))
        return cls(nw / width, nh / height, (model_w - nw) // 2, (model_h - nh) // 2,
                   (nw, nh), (width, height), (model_w, model_h))

    @property
    def scale(self) -> float:
        return self.sx

    def forward(self, img: np.ndarray) -> np.ndarray:
        """Input image (H, W, C) -> (h, w, C) model input, zero padding."""
        nw, nh = self.inner
        interp = cv2.INTER_AREA if nw < self.input_size[0] else cv2.INTER_LINEAR
        small = cv2.resize(img, (nw, nh), interpolation=interp)
        canvas = np.zeros((self.model_size[1], self.model_size[0]) + img.shape[2:], img.dtype)
        canvas[self.oy:self.oy + nh, self.ox:self.ox + nw] = small.reshape(
            (nh, nw) + img.shape[2:])
        return canvas

    def backward(self, out: np.ndarray, interpolation=cv2.INTER_LINEAR) -> np.ndarray:
        """Model-size map (h, w[, C]) -> the input image's pixels."""
        nw, nh = self.inner
        crop = np.ascontiguousarray(out[self.oy:self.oy + nh, self.ox:self.ox + nw])
        return cv2.resize(crop, self.input_size, interpolation=interpolation)
