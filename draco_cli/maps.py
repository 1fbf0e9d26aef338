"""The maps a model predicts for one photo, as one typed object (draco_cli.runtime)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .conventions import foreground, valid_nocs

_KEYS = ("depth", "mask", "nocs")


@dataclass
class Maps:
    """One photo's predictions at the photo's size.

    depth (H, W) in scene units (rescaled to the photo's camera when its focal
    was given), mask (H, W) foreground probability, nocs (H, W, 3) in [0, 1];
    crop (x0, y0, s, s) is the square of the second pass when one ran, else None.
    ``maps["mask"]`` reads like the dict this used to be.
    """

    depth: np.ndarray
    mask: np.ndarray
    nocs: np.ndarray
    crop: tuple[int, int, int, int] | None = None

    @property
    def foreground(self) -> np.ndarray:
        """(H, W) bool: mask probability above conventions.MASK_THRESHOLD."""
        return foreground(self.mask)

    @property
    def valid(self) -> np.ndarray:
        """(H, W) bool: pixels with a NOCS value (not 0 in every channel)."""
        return valid_nocs(self.nocs)

    def keys(self) -> tuple[str, ...]:
        return _KEYS + (("crop",) if self.crop is not None else ())

    def __contains__(self, key: object) -> bool:
        return key in self.keys()

    def __iter__(self):
        return iter(self.keys())

    def __getitem__(self, key: str):
        if key not in self.keys():
            raise KeyError(key)
        return getattr(self, key)

    def get(self, key: str, default=None):
        return self[key] if key in self else default
