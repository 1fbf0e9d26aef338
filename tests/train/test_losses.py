"""Losses: known answers and gradients."""
from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from draco_cli.train.losses import (VGG16Features, mask_bce, masked_mean, perceptual,  # noqa
                                    photometric, smoothness, ssim)


def test_ssim_identity_and_drop():
    x = torch.rand(2, 3, 16, 16)
    assert torch.allclose(ssim(x, x), torch.ones_like(x), atol=1e-5)
    assert ssim(x, torch.rand(2, 3, 16, 16)).mean() < 0.5


def test_photometric_zero_on_identity_and_masked():
    x = torch.rand(1, 3, 8, 8)
    m = torch.zeros(1, 1, 8, 8)
    m[..., 2:5, 2:5] = 1
    assert photometric(x, x, m) == 0
    y = x.clone()
    y[..., 6:, 6:] = 0  # outside the mask (and outside the SSIM window of it)
    assert photometric(y, x, m) == pytest.approx(0.0, abs=1e-7)
    # SSIM of black against white is ~0: 0.15 * (1 - 0) / 2 + 0.85 * 1.
    assert photometric(torch.zeros_like(x), torch.ones_like(x), m) == pytest.approx(0.925, abs=1e-4)


def test_empty_mask_gives_zero_not_nan():
    x = torch.rand(1, 3, 8, 8)
    assert masked_mean(x, torch.zeros(1, 1, 8, 8)) == 0


def test_smoothness_edge_aware():
    img = torch.zeros(1, 3, 8, 8)
    m = torch.ones(1, 1, 8, 8)
    flat = torch.ones(1, 1, 8, 8)
    assert smoothness(flat, img, m) == 0
    step = flat.clone()
    step[..., 4:] = 2
    plain = smoothness(step, img, m)
    edge_img = img.clone()
    edge_img[..., 4:] = 1          # an image edge where the depth steps
    assert smoothness(step, edge_img, m) < plain * 0.5


def test_mask_bce_prefers_the_truth():
    target = torch.zeros(1, 1, 8, 8)
    target[..., 3:5, 3:5] = 1
    good = (target * 2 - 1) * 5
    assert mask_bce(good, target) < mask_bce(torch.zeros_like(good), target) < \
        mask_bce(-good, target)


def test_perceptual_masked_and_random_features():
    vgg = VGG16Features(seed=0)
    x = torch.rand(1, 3, 16, 16)
    m = torch.ones(1, 1, 16, 16)
    assert perceptual(vgg, x, x, m) == 0
    assert perceptual(vgg, x, torch.rand(1, 3, 16, 16), m) > 0
    assert not any(p.requires_grad for p in vgg.parameters())


def test_loss_gradients():
    x = torch.rand(1, 3, 6, 6, dtype=torch.float64, requires_grad=True)
    y = torch.rand(1, 3, 6, 6, dtype=torch.float64)
    m = torch.ones(1, 1, 6, 6, dtype=torch.float64)
    assert torch.autograd.gradcheck(lambda a: photometric(a, y, m), (x,), atol=1e-4)
