"""DRACO's losses, each a small function (paper Sec. IV; docs/CONVENTIONS.md).

All take (B, C, H, W) tensors and a mask (B, 1, H, W) in {0, 1} over which
they average; a mask with no pixels gives a zero loss, not NaN.
"""
from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

# The constants are shared with the numpy copies in evaluate.py.
from ..conventions import ALPHA, MASK_THRESHOLD, SSIM_C1 as C1, SSIM_C2 as C2
from ..files import DracoIOError


def masked_mean(x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean of x (B, C, H, W) over the pixels where mask (B, 1, H, W) is set."""
    m = mask.expand_as(x)
    return (x * m).sum() / m.sum().clamp(min=1.0)


def _box3(x: torch.Tensor) -> torch.Tensor:
    s = x[..., :-2] + x[..., 1:-1] + x[..., 2:]
    return (s[..., :-2, :] + s[..., 1:-1, :] + s[..., 2:, :]) / 9


class _Box3(torch.autograd.Function):
    """F.avg_pool2d(x, 3, 1) (3x3 mean, no padding) as shifted sums; its adjoint is the same
    filter over the gradient zero-padded by 2. Equal up to rounding, and on the CPU about
    5x faster than avg_pool2d forward and backward (docs/RESULTS.md, training throughput)."""

    @staticmethod
    def forward(ctx, x):
        return _box3(x)

    @staticmethod
    def backward(ctx, grad):
        return _box3(F.pad(grad, (2, 2, 2, 2)))


def box3(x: torch.Tensor) -> torch.Tensor:
    """3x3 mean of x (..., H, W) without padding: (..., H - 2, W - 2)."""
    return _Box3.apply(x)


def ssim(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Per-pixel SSIM (B, C, H, W) on 3x3 windows (reflection padded)."""
    x, y = F.pad(x, (1, 1, 1, 1), mode="reflect"), F.pad(y, (1, 1, 1, 1), mode="reflect")
    mx, my = box3(x), box3(y)
    sx = box3(x * x) - mx * mx
    sy = box3(y * y) - my * my
    sxy = box3(x * y) - mx * my
    num = (2 * mx * my + C1) * (2 * sxy + C2)
    den = (mx * mx + my * my + C1) * (sx + sy + C2)
    return num / den


def photometric_map(pred: torch.Tensor, target: torch.Tensor, alpha: float = ALPHA
                    ) -> torch.Tensor:
    """Per-pixel L_ph (B, 1, H, W) = alpha/2 (1 - SSIM) + (1 - alpha) |pred - target|."""
    d_ssim = torch.clamp((1 - ssim(pred, target)) / 2, 0, 1)   # = (1 - SSIM) / 2
    l1 = (pred - target).abs()
    return (alpha * d_ssim + (1 - alpha) * l1).mean(1, keepdim=True)


def photometric(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor,
                alpha: float = ALPHA) -> torch.Tensor:
    """L_ph averaged over mask (paper eq. 1)."""
    return masked_mean(photometric_map(pred, target, alpha), mask)


def smoothness(value: torch.Tensor, image: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Edge-aware L_smooth = |dx D| e^{-|dx I|} + |dy D| e^{-|dy I|}, over mask.

    value (B, C, H, W), e.g. depth normalised by its mean (monodepth2), image
    (B, 3, H, W).
    """
    dx = (value[..., :, 1:] - value[..., :, :-1]).abs().mean(1, keepdim=True)
    dy = (value[..., 1:, :] - value[..., :-1, :]).abs().mean(1, keepdim=True)
    ix = (image[..., :, 1:] - image[..., :, :-1]).abs().mean(1, keepdim=True)
    iy = (image[..., 1:, :] - image[..., :-1, :]).abs().mean(1, keepdim=True)
    mx = mask[..., :, 1:] * mask[..., :, :-1]
    my = mask[..., 1:, :] * mask[..., :-1, :]
    return masked_mean(dx * torch.exp(-ix), mx) + masked_mean(dy * torch.exp(-iy), my)


def geometric(nocs: torch.Tensor, warped: list[torch.Tensor], valid: list[torch.Tensor],
              mask: torch.Tensor) -> torch.Tensor:
    """L_geo: masked L1 between the target's NOCS (B, 3, H, W) and each neighbour's NOCS
    warped into the target (same shape), averaged over neighbours."""
    return sum(masked_mean((w - nocs).abs(), mask * v) for w, v in zip(warped, valid)) / len(
        warped)


def mask_bce(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """L_m: BCE with the foreground weighted by 1 / its pixel fraction (per batch)."""
    frac = target.mean().clamp(min=1e-3)
    weight = torch.where(target > MASK_THRESHOLD, 1.0 / frac, torch.ones_like(target))
    return F.binary_cross_entropy_with_logits(logits, target, weight=weight) * frac


class VGG16Features(nn.Module):
    """VGG-16 up to relu2_2, laid out like torchvision's ``vgg16().features[:9]``.

    A torchvision VGG-16 state dict (ImageNet weights, if the user has them)
    loads with ``load_torchvision``; without one the features are fixed
    random (the trainer measures what that does). Never trained here.
    """

    def __init__(self, seed: int = 0):
        super().__init__()
        self.features = nn.Sequential(
            nn.Conv2d(3, 64, 3, padding=1), nn.ReLU(inplace=False),
            nn.Conv2d(64, 64, 3, padding=1), nn.ReLU(inplace=False),
            nn.MaxPool2d(2, 2),
            nn.Conv2d(64, 128, 3, padding=1), nn.ReLU(inplace=False),
            nn.Conv2d(128, 128, 3, padding=1), nn.ReLU(inplace=False))
        g = torch.Generator().manual_seed(seed)
        for m in self.features:
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, generator=g)
                nn.init.zeros_(m.bias)
        self.register_buffer("mean", torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1))
        self.register_buffer("std", torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1))
        self.requires_grad_(False)
        self.pretrained = False

    def load_torchvision(self, path: str) -> None:
        state = torch.load(path, map_location="cpu", weights_only=True)
        own = {k: v for k, v in state.items() if k.startswith("features.") and
               int(k.split(".")[1]) < 9}
        missing = set(self.state_dict()) - set(own) - {"mean", "std"}
        if missing:
            raise DracoIOError(f"{path}: not a torchvision VGG-16 state dict (missing "
                             f"{sorted(missing)[:3]})")
        self.load_state_dict(own, strict=False)
        self.pretrained = True

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.features((x - self.mean) / self.std)


def perceptual(vgg: VGG16Features, pred: torch.Tensor, target: torch.Tensor,
               mask: torch.Tensor, target_features: torch.Tensor | None = None
               ) -> torch.Tensor:
    """L_per: L1 between relu2_2 features, responses outside the mask zeroed.
    target_features: vgg(target), when the caller shares it between several preds."""
    fm = F.interpolate(mask, scale_factor=0.5, mode="nearest")
    ft = vgg(target) if target_features is None else target_features
    fp, ft = vgg(pred) * fm, ft * fm
    return masked_mean((fp - ft).abs(), fm)
