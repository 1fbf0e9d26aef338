"""C3DPO (Novotny et al., ICCV 2019): canonical 3D keypoints from 2D keypoints alone.

phi maps one view's visible 2D keypoints to shape coefficients alpha and a
camera rotation R; the shape layer (weight = basis, bias = mean shape) turns
alpha into the canonical shape X (K, 3), and R @ X, projected
orthographically, must reproduce the keypoints. psi sees X under a random
3D rotation and must recover the same X through the same shape layer: that
makes the canonical frame consistent across instances and views.

Keypoints enter in normalised camera coordinates (K^-1 [u, v, 1]), centred
on the visible mean and scaled to unit RMS radius, so that orthographic
projection is the weak-perspective approximation of the real camera and the
intrinsics drop out. Trained on the training split's keypoints only.
"""
from __future__ import annotations

import io
from dataclasses import asdict, dataclass

import numpy as np
import torch
import torch.nn as nn

from .. import files


@dataclass
class C3DPOConfig:
    n_keypoints: int
    n_basis: int = 10        # D, shape coefficients (paper: 10)
    width: int = 1024        # trunk width (paper: 1024)
    blocks: int = 6          # bottleneck residual blocks (paper: 6)
    sigma: float = 0.01      # pseudo-Huber scale of both losses (normalised units)
    w_canonical: float = 1.0


def normalise_keypoints(kp: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                 np.ndarray, np.ndarray]:
    """Pixel keypoints (N, K, 3) [u, v, visible] and intrinsics (N, 3, 3) ->
    centred, unit-RMS normalised camera coordinates (N, K, 2), visibility (N, K),
    the centre (N, 2) and the scale (N,) such that xy = centre + scale * kp_norm."""
    vis = kp[..., 2] > 0
    fx, fy, cx, cy = K[:, 0, 0, None], K[:, 1, 1, None], K[:, 0, 2, None], K[:, 1, 2, None]
    xy = np.stack([(kp[..., 0] - cx) / fx, (kp[..., 1] - cy) / fy], -1)
    w = vis[..., None].astype(np.float64)
    n = np.maximum(w.sum(1), 1)
    centre = (xy * w).sum(1) / n
    d = (xy - centre[:, None]) * w
    scale = np.sqrt((d ** 2).sum((1, 2)) / n[:, 0])
    scale = np.where(scale > 0, scale, 1.0)
    return (d / scale[:, None, None]).astype(np.float32), vis, centre, scale


def so3_exp(w: torch.Tensor) -> torch.Tensor:
    """Rodrigues: axis-angle (B, 3) -> rotation matrices (B, 3, 3)."""
    theta = w.norm(dim=-1, keepdim=True).clamp(min=1e-8)
    k = w / theta
    Kx = torch.zeros(w.shape[0], 3, 3, dtype=w.dtype, device=w.device)
    Kx[:, 0, 1], Kx[:, 0, 2], Kx[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    Kx = Kx - Kx.transpose(1, 2)
    s, c = torch.sin(theta)[..., None], torch.cos(theta)[..., None]
    eye = torch.eye(3, dtype=w.dtype, device=w.device).expand_as(Kx)
    return eye + s * Kx + (1 - c) * Kx @ Kx


def random_rotations(n: int, gen: torch.Generator | None = None) -> torch.Tensor:
    """Uniform random rotations (n, 3, 3) from normalised quaternions."""
    q = torch.randn(n, 4, generator=gen)
    q = q / q.norm(dim=1, keepdim=True)
    a, b, c, d = q.unbind(1)
    return torch.stack([
        a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (b * d + a * c),
        2 * (b * c + a * d), a * a - b * b + c * c - d * d, 2 * (c * d - a * b),
        2 * (b * d - a * c), 2 * (c * d + a * b), a * a - b * b - c * c + d * d], 1).view(n, 3, 3)


def pseudo_huber(dist: torch.Tensor, sigma: float) -> torch.Tensor:
    """sigma^2 (sqrt(1 + (dist / sigma)^2) - 1): quadratic near 0, linear far away."""
    return sigma ** 2 * (torch.sqrt(1 + (dist / sigma) ** 2) - 1)


class _Bottleneck(nn.Module):
    def __init__(self, width: int):
        super().__init__()
        mid = width // 4
        self.body = nn.Sequential(
            nn.Linear(width, mid), nn.BatchNorm1d(mid), nn.ReLU(inplace=True),
            nn.Linear(mid, mid), nn.BatchNorm1d(mid), nn.ReLU(inplace=True),
            nn.Linear(mid, width), nn.BatchNorm1d(width))

    def forward(self, x):
        return torch.relu(x + self.body(x))


def _trunk(cin: int, width: int, blocks: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(cin, width), nn.BatchNorm1d(width), nn.ReLU(inplace=True),
                         *[_Bottleneck(width) for _ in range(blocks)])


class C3DPO(nn.Module):
    """phi (2D keypoints -> alpha, R), the shared shape layer, and psi (canonicalizer)."""

    def __init__(self, cfg: C3DPOConfig):
        super().__init__()
        self.cfg = cfg
        k, d = cfg.n_keypoints, cfg.n_basis
        self.phi = _trunk(3 * k, cfg.width, cfg.blocks)
        self.alpha = nn.Linear(cfg.width, d)
        self.log_rotation = nn.Linear(cfg.width, 3)
        self.shape_layer = nn.Linear(d, 3 * k)           # weight: basis, bias: mean shape
        self.psi = _trunk(3 * k, cfg.width, cfg.blocks)
        self.psi_alpha = nn.Linear(cfg.width, d)

    def shape(self, alpha: torch.Tensor) -> torch.Tensor:
        """Canonical shape (B, K, 3) from coefficients, centred on its mean."""
        X = self.shape_layer(alpha).view(alpha.shape[0], self.cfg.n_keypoints, 3)
        return X - X.mean(1, keepdim=True)

    def forward(self, kp: torch.Tensor, vis: torch.Tensor) -> dict[str, torch.Tensor]:
        """kp (B, K, 2) normalised, vis (B, K) -> X canonical (B, K, 3), R (B, 3, 3),
        Y = R X in the camera frame (B, K, 3)."""
        v = vis.float()
        h = self.phi(torch.cat([kp * v[..., None], v[..., None]], -1).flatten(1))
        X = self.shape(self.alpha(h))
        R = so3_exp(self.log_rotation(h))
        return {"X": X, "R": R, "Y": X @ R.transpose(1, 2)}

    def canonicalize(self, X: torch.Tensor) -> torch.Tensor:
        """psi: a (rotated) shape (B, K, 3) -> the canonical shape it should come from."""
        return self.shape(self.psi_alpha(self.psi(X.flatten(1))))


def reprojection_loss(Y: torch.Tensor, kp: torch.Tensor, vis: torch.Tensor,
                      sigma: float) -> torch.Tensor:
    """Pseudo-Huber of the orthographic reprojection error over visible keypoints.

    Y (B, K, 3) camera frame; kp (B, K, 2) centred on the visible mean; vis (B, K)."""
    v = vis.float()
    proj = Y[..., :2]
    proj = proj - (proj * v[..., None]).sum(1, keepdim=True) / v.sum(1).clamp(min=1)[:, None,
                                                                                     None]
    err = pseudo_huber((proj - kp).norm(dim=-1), sigma)
    return (err * v).sum() / v.sum().clamp(min=1)


def canonicalization_loss(model: C3DPO, X: torch.Tensor, gen: torch.Generator | None = None,
                          n_rot: int = 1) -> torch.Tensor:
    """psi must undo random rotations of the canonical shape X (B, K, 3)."""
    Xs = X.repeat(n_rot, 1, 1)
    Q = random_rotations(len(Xs), gen).to(X)
    back = model.canonicalize(Xs @ Q.transpose(1, 2))
    return pseudo_huber((back - Xs).norm(dim=-1), model.cfg.sigma).mean()


def inplane_rotate(kp: torch.Tensor, gen: torch.Generator | None = None) -> torch.Tensor:
    """Random rotation about the optical axis of centred 2D keypoints (B, K, 2)."""
    a = 2 * np.pi * torch.rand(kp.shape[0], generator=gen).to(kp)
    c, s = torch.cos(a), torch.sin(a)
    Rz = torch.stack([c, -s, s, c], 1).view(-1, 2, 2)
    return kp @ Rz.transpose(1, 2)


def losses(model: C3DPO, kp: torch.Tensor, vis: torch.Tensor,
           gen: torch.Generator | None = None, augment: bool = True) -> dict[str, torch.Tensor]:
    if augment:
        kp = inplane_rotate(kp, gen)
    out = model(kp, vis)
    rep = reprojection_loss(out["Y"], kp, vis, model.cfg.sigma)
    can = canonicalization_loss(model, out["X"], gen)
    return {"reprojection": rep, "canonical": can, "total": rep + model.cfg.w_canonical * can}


@torch.no_grad()
def predict(model: C3DPO, kp: np.ndarray, vis: np.ndarray, batch: int = 4096
            ) -> dict[str, np.ndarray]:
    """Eval-mode predictions for normalised keypoints (N, K, 2) -> X, R, Y as numpy."""
    model.eval()
    outs = [model(torch.from_numpy(kp[b:b + batch]), torch.from_numpy(vis[b:b + batch]))
            for b in range(0, len(kp), batch)]
    return {k: torch.cat([o[k] for o in outs]).numpy().astype(np.float64) for k in outs[0]}


def save(model: C3DPO, path, extra: dict | None = None) -> None:
    buf = io.BytesIO()
    torch.save({"c3dpo": asdict(model.cfg), "model": model.state_dict(), **(extra or {})}, buf)
    files.atomic_write_bytes(path, buf.getvalue())


def load(path) -> tuple[C3DPO, dict]:
    state = torch.load(path, map_location="cpu", weights_only=False)
    model = C3DPO(C3DPOConfig(**state["c3dpo"]))
    model.load_state_dict(state["model"])
    return model.eval(), state
