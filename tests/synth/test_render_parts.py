"""The renderer's fast building blocks give what the plain NumPy they replace gives,
bit for bit (datasets are re-rendered from their seeds and must not change)."""
from __future__ import annotations

import numpy as np

from draco_cli.geometry.camera import look_at, project
from draco_cli.synth import car
from draco_cli.synth.render import _dot, _hull_points, _unique_ids


def test_unique_ids_is_np_unique():
    ids = np.random.default_rng(0).integers(0, 500, (300, 4))
    unique, inverse = _unique_ids(ids, 500)
    ref, ref_inverse = np.unique(ids, return_inverse=True)
    assert np.array_equal(unique, ref)
    assert np.array_equal(inverse, ref_inverse.reshape(ids.shape))


def test_float32_dot_has_einsums_bits():
    rng = np.random.default_rng(1)
    a, b = (rng.normal(size=(100_000, 3)).astype(np.float32) for _ in range(2))
    assert np.array_equal(_dot(a, b), np.einsum("ij,ij->i", a, b))


def test_hull_projection_bounds_the_mesh():
    rng = np.random.default_rng(2)
    shape = car.build(car.sample_params(rng), 1.0)
    hull = _hull_points(shape.vertices)
    assert len(hull) < len(shape.vertices)
    K = np.array([[140.0, 0, 63.5], [0, 140.0, 63.5], [0, 0, 1]])
    for eye in ([2.0, 0.6, 1.0], [-0.5, 1.5, -2.0], [0.0, -0.4, 2.5]):
        T = look_at(np.array(eye), np.zeros(3))
        uv_all, _ = project(shape.vertices, K, T)
        uv_hull, _ = project(hull, K, T)
        assert np.allclose(uv_hull.min(0), uv_all.min(0), atol=1e-9)
        assert np.allclose(uv_hull.max(0), uv_all.max(0), atol=1e-9)
