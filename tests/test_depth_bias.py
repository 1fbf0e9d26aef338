"""benchmarks/depth_bias.py: the ratio's known answers; bad input is one line."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import depth_bias  # noqa: E402
from clitools import benchmark_error  # noqa: E402


def test_ratio_inside_the_eroded_mask():
    gt = np.full((20, 20), 2.0)
    mask = np.zeros((20, 20), bool)
    mask[4:16, 4:16] = True
    pred = np.where(mask, 2.1, 9.0)
    pred[4, 4:16] = 50.0                       # the outline's pixels do not count
    assert depth_bias.depth_ratio(pred, gt, mask) == 1.05
    assert depth_bias.depth_ratio(pred, gt, mask, erode=6) is None   # nothing left


def test_not_a_dataset(tmp_path):
    line = benchmark_error(["--data", str(tmp_path / "none"), "car"], "depth_bias")
    assert str(tmp_path / "none") in line
