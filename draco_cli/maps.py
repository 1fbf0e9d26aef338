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
    crop (x0, y0, s, s) is the square of the second pass when one ran, else None;
    snapped (H, W) bool is the foreground after the mask was snapped to the photo's
    colours and/or isolated (Model.set_grabcut, set_isolate) when either ran.
    ``maps["mask"]`` reads like the dict this used to be.
    """

    depth: np.ndarray
    mask: np.ndarray
    nocs: np.ndarray
    crop: tuple[int, int, int, int] | None = None
    snapped: np.ndarray | None = None

    @property
    def foreground(self) -> np.ndarray:
        """(H, W) bool: the mask snapped to the photo and/or isolated (draco_cli.segment)
        when that ran, else mask probability above conventions.MASK_THRESHOLD."""
        return self.snapped if self.snapped is not None else foreground(self.mask)

    @property
    def pose_pixels(self) -> np.ndarray:
        """(H, W) bool: the pixels pose is estimated from: the network's own foreground,
        snapped or not. Its depth and NOCS are its own best where it saw the object;
        pose from the snapped mask, or from what both agree on, lost 0.3 to 1.5 points
        of pose mAP on val (docs/RESULTS.md, "Snapping the mask to the photo")."""
        return foreground(self.mask)

    @property
    def nbytes(self) -> int:
        """The memory the maps hold."""
        return sum(a.nbytes for a in (self.depth, self.mask, self.nocs, self.snapped)
                   if a is not None)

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
