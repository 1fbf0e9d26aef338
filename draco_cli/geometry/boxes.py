"""Oriented 3D boxes: the corners of a box of given extents, centre and axes.

Shared by the pose (its posed box) and the renderer (an instance's tight box),
so neither imports the other.
"""
from __future__ import annotations

import numpy as np


def box_corners(R: np.ndarray, t: np.ndarray, size: np.ndarray) -> np.ndarray:
    """(8, 3) corners of a box of extents size (3,) centred at t, axes R (3, 3).

    Corner k has the signs of bits (x = bit 2, y = bit 1, z = bit 0).
    """
    signs = np.array([[1 if k & 4 else -1, 1 if k & 2 else -1, 1 if k & 1 else -1]
                      for k in range(8)], float)
    return (signs * (np.asarray(size) / 2)) @ np.asarray(R).T + np.asarray(t)
