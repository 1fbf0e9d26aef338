"""benchmarks/background_cues.py: its background variants leave the car as it is."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import background_cues  # noqa: E402

BACKGROUND_ONLY = ("grey", "white", "wall-above-flat", "floor-grey", "wall-grey", "wall-flat",
                   "wall-flat-sides", "wall-flat-inside", "ring-only", "ring-grey")


@pytest.mark.parametrize("name", BACKGROUND_ONLY)
def test_background_variants_change_only_the_background(name):
    rng = np.random.default_rng(0)
    photo = rng.uniform(0, 1, (60, 90, 3)).astype(np.float32)
    gt = np.zeros((60, 90), bool)
    gt[20:45, 30:70] = True
    img, truth = background_cues.variant(name, photo, gt)
    assert img.shape == photo.shape and np.array_equal(truth, gt)
    assert np.array_equal(img[gt], photo[gt])
    assert not np.array_equal(img, photo)


def test_wall_halves_split_the_background():
    photo = np.random.default_rng(1).uniform(0, 1, (60, 90, 3)).astype(np.float32)
    gt = np.zeros((60, 90), bool)
    gt[20:45, 30:70] = True
    changed = {n: (background_cues.variant(n, photo, gt)[0] != photo).any(-1)
               for n in ("wall-flat", "wall-flat-sides", "wall-flat-inside")}
    assert np.array_equal(changed["wall-flat-sides"] | changed["wall-flat-inside"],
                          changed["wall-flat"])
    assert not (changed["wall-flat-sides"] & changed["wall-flat-inside"]).any()
    assert not changed["wall-flat"][32:].any()          # below the car's middle row
