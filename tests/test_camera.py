"""Pinhole geometry: known answers and properties."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from draco_cli.geometry.camera import (backproject, intrinsics_from_fov, look_at, pixel_grid,
                              pixel_rays, project, transform)

K = intrinsics_from_fov(128, 96, 48.0)


def test_intrinsics_known_answer():
    K90 = intrinsics_from_fov(640, 480, 90.0)
    assert np.allclose(K90, [[320, 0, 319.5], [0, 320, 239.5], [0, 0, 1]])
    with pytest.raises(ValueError):
        intrinsics_from_fov(0, 10, 45)


finite = st.floats(-2, 2)


@given(st.tuples(finite, finite, finite), st.tuples(finite, finite, finite))
def test_look_at_is_a_camera_looking_at_the_target(eye, target):
    eye, target = np.array(eye), np.array(target)
    d = target - eye
    if np.linalg.norm(d) < 1e-2 or np.linalg.norm(np.cross(d, [0, 1, 0])) < 1e-2 * np.linalg.norm(d):
        return
    T = look_at(eye, target)
    R = T[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-9) and np.isclose(np.linalg.det(R), 1)
    uv, z = project(target[None], K, T)
    assert np.allclose(uv, [[K[0, 2], K[1, 2]]], atol=1e-6) and z[0] > 0
    # World up appears up in the image (smaller v).
    uv_up, _ = project((target + [0, 0.01, 0])[None], K, T)
    assert uv_up[0, 1] < K[1, 2]


@given(st.floats(0.5, 5), st.integers(0, 127), st.integers(0, 95))
def test_backproject_then_project_is_identity(z, u, v):
    depth = np.zeros((96, 128))
    depth[v, u] = z
    p = backproject(depth, K)[v, u]
    T = np.eye(4)
    uv, zz = project(p[None], K, T)
    assert np.allclose(uv[0], [u, v], atol=1e-9) and np.isclose(zz[0], z)


def test_rays_have_unit_camera_z():
    T = look_at([1.0, 0.5, 2.0], [0, 0, 0])
    rays = pixel_rays(K, T, pixel_grid(128, 96))
    d_cam = rays[..., 3:] @ T[:3, :3]
    assert np.allclose(d_cam[..., 2], 1.0)
    # The centre pixel's ray goes through the principal point.
    uv, _ = project(transform(T, np.array([[0.0, 0.0, 1.0]])) , K, T)
    assert np.allclose(uv, [[K[0, 2], K[1, 2]]])


def test_pixel_grid_subsamples():
    g = pixel_grid(3, 2, [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)])
    assert g.shape == (4, 6, 2)
    assert np.allclose(g[0, 0], [-0.25, -0.25]) and np.allclose(g[1, 1], [0.25, 0.25])
    assert np.allclose(g.reshape(2, 2, 3, 2, 2).mean(axis=(1, 3)), pixel_grid(3, 2))
