"""The numpy (runtime, evaluation) and torch (training) copies of one quantity agree."""
from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from draco_cli import canon, evaluate, metrics  # noqa: E402
from draco_cli.train import losses, warp  # noqa: E402

K = np.array([[60.0, 0, 23.5], [0, 58.0, 15.5], [0, 0, 1]])


def _images(seed=0, h=32, w=48):
    rng = np.random.default_rng(seed)
    a = rng.random((h, w, 3))
    b = np.clip(a + 0.1 * rng.standard_normal((h, w, 3)), 0, 1)
    return a, b


def _t(img):          # (H, W, C) numpy -> (1, C, H, W) float64 tensor
    return torch.from_numpy(img).permute(2, 0, 1)[None].double()


def test_ssim_numpy_equals_torch():
    a, b = _images()
    np_ssim = evaluate._ssim(a, b)
    t_ssim = losses.ssim(_t(a), _t(b))[0].permute(1, 2, 0).numpy()
    np.testing.assert_allclose(np_ssim, t_ssim, rtol=1e-9, atol=1e-12)


def test_photometric_numpy_equals_torch():
    a, b = _images(1)
    np_map = evaluate.photometric_map(a, b)
    t_map = losses.photometric_map(_t(a), _t(b))[0, 0].numpy()
    np.testing.assert_allclose(np_map, t_map, rtol=1e-9, atol=1e-12)


def test_n_depth_numpy_equals_torch():
    rng = np.random.default_rng(2)
    depth = 1 + rng.random((32, 48))
    mask = rng.random((32, 48)) > 0.3
    M = np.eye(4)
    M[:3, :3] = 0.4 * np.linalg.qr(rng.standard_normal((3, 3)))[0]
    M[:3, 3] = [0.5, 0.4, 0.6]
    np_n = canon.n_depth(M, depth, mask, K)
    t_n = warp.n_depth(torch.from_numpy(depth)[None, None], torch.from_numpy(K)[None],
                       torch.from_numpy(M)[None])[0].permute(1, 2, 0).numpy()
    np.testing.assert_allclose(np_n[mask], t_n[mask], rtol=1e-12, atol=1e-12)
    assert (np_n[~mask] == 0).all()


def test_depth_and_mask_metrics():
    pred, gt = np.array([[1.0, 2.0], [3.0, 4.0]]), np.array([[2.0, 2.0], [3.0, 8.0]])
    m = np.array([[True, False], [False, True]])
    assert metrics.depth_errors(pred, gt, m) == (2.5, 0.5)
    assert metrics.mask_overlap(m, np.ones_like(m)) == (2, 4)
