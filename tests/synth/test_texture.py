"""Procedural texture building blocks."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from draco_cli.synth.shading import band, periodic_table, value_noise

TABLE = periodic_table(np.random.default_rng(0)).astype(np.float32)


def test_band_known_answers():
    fp = np.array([1.0])
    assert band(np.array([0.0]), 0.5, fp)[0] == 1.0       # pixel exactly covers the band
    assert band(np.array([0.5]), 0.5, fp)[0] == 0.5       # centred on the edge
    assert band(np.array([2.0]), 0.5, fp)[0] == 0.0       # far away
    assert np.isclose(band(np.array([0.0]), 0.1, fp)[0], 0.2)  # thin line: its width


@given(st.floats(-3, 3), st.floats(0.001, 1), st.floats(0.01, 2))
def test_band_is_a_coverage(x, half, fp):
    c = band(np.array([x]), half, np.array([fp]))[0]
    assert 0.0 <= c <= 1.0 + 1e-12
    assert c <= 2 * half / fp + 1e-9


@settings(max_examples=50)
@given(st.lists(st.floats(-50, 50), min_size=3, max_size=3))
def test_value_noise_range_and_continuity(p):
    q = np.array([p], np.float32)
    v = value_noise(q, TABLE)[0]
    assert 0.0 <= v <= 1.0
    near = value_noise(q + 1e-3, TABLE)[0]
    assert abs(near - v) < 0.01


def test_value_noise_is_periodic_and_varied():
    q = np.random.default_rng(1).uniform(0, 32, (500, 3)).astype(np.float32)
    assert np.allclose(value_noise(q, TABLE), value_noise(q + 32, TABLE), atol=1e-5)
    assert value_noise(q, TABLE).std() > 0.08
