"""The conventions and constants the numpy and torch code share (docs/CONVENTIONS.md).

Lowest layer: numpy only, imports nothing of the package. A quantity that
both the runtime (numpy) and training (torch) compute takes its constants
from here, so the two cannot drift apart.
"""
from __future__ import annotations

import numpy as np

# A mask probability above this is the object (every prediction, metric and figure).
MASK_THRESHOLD = 0.5
# GrabCut's least working longer side in pixels (draco_cli.segment; a card's max_side lets
# a larger photo be cut at its own size). Here so that the CLI can name it without cv2.
GRABCUT_SIDE = 256
# NOCS value of the cube's centre: a canonical point c maps to p = c / d + NOCS_CENTRE.
NOCS_CENTRE = 0.5
# Pixel centres sit at integer coordinates: pixel u covers [u - 0.5, u + 0.5).
PIXEL_CENTRE = 0.5
# Photometric loss L_ph = ALPHA * dssim + (1 - ALPHA) * |I_hat - I| (paper eq. 1).
ALPHA = 0.15
# SSIM's stabilisers on a 3 x 3 window (images in [0, 1]).
SSIM_C1 = 0.01 ** 2
SSIM_C2 = 0.03 ** 2
# The canonical keypoints' largest extent maps to this fraction of the NOCS cube.
NOCS_FILL = 0.85
# The backdrop of the isolating pass (runtime, Model.set_isolate) and of the training
# inputs that prepare a model for it (train.data.isolation_inputs): mid grey as a plain
# studio wall of the renders (0.3, 0.75, the photo's mean or a blur of it did no better
# on the turntable photos; docs/RESULTS.md, session 26).
ISOLATION_GREY = 0.5


def foreground(mask: np.ndarray) -> np.ndarray:
    """Object pixels (bool, the mask's shape) of a mask probability map (H, W) in [0, 1]."""
    return mask > MASK_THRESHOLD


def valid_nocs(nocs: np.ndarray) -> np.ndarray:
    """Pixels (H, W) bool that carry a NOCS value: 0 in every channel is background.

    nocs: (H, W, 3) in [0, 1].
    """
    return nocs.max(-1) > 0
