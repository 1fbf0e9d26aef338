"""benchmarks/calibration_check.py: the ground-truth factor on known cameras; bad input is
one line."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import calibration_check  # noqa: E402
from clitools import benchmark_error  # noqa: E402
from draco_cli.geometry.camera import look_at  # noqa: E402
from draco_cli.geometry.depth_scale import consistent_scale  # noqa: E402


def cameras(n: int = 8) -> np.ndarray:
    """(n, 4, 4) T_world_cam on a circle of radius 1.3 around the origin, looking at it."""
    return np.stack([look_at([1.3 * np.sin(a), 0.3, 1.3 * np.cos(a)], np.zeros(3))
                     for a in np.linspace(0, 2 * np.pi, n, endpoint=False)])


def test_depth_too_near_by_b_gives_b_both_ways():
    T = cameras()
    true = np.linalg.inv(T)[:, :3, 3]
    for b in (0.95, 1.0, 1.04):
        centres = true / b
        assert calibration_check.true_distance_factor(T, centres) == pytest.approx(b)
        assert consistent_scale(T, centres) == pytest.approx(b)


def test_a_sideways_error_does_not_count_as_distance():
    T = cameras()
    true = np.linalg.inv(T)[:, :3, 3]
    sideways = np.cross(true, [0.0, 1.0, 0.0])
    sideways *= 0.05 / np.linalg.norm(sideways, axis=1, keepdims=True)
    assert calibration_check.true_distance_factor(T, true + sideways) == pytest.approx(1.0)


def test_not_a_dataset(tmp_path):
    line = benchmark_error(["--data", str(tmp_path / "none"), "car"], "calibration_check")
    assert str(tmp_path / "none") in line
