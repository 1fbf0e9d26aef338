"""Differentiable inverse warp (monodepth2-style; conventions: docs/CONVENTIONS.md).

OpenCV pinhole with pixel centres at integer coordinates: grid_sample is
called with align_corners=True, which maps -1 and +1 to the centres of the
first and last pixels. Poses are camera-to-world 4x4 (T_world_cam); the
transform taking target-camera points to source-camera points is
inv(T_world_cam[src]) @ T_world_cam[tgt].
"""
from __future__ import annotations

import torch
import torch.nn.functional as F


def pixel_grid(h: int, w: int, device=None, dtype=torch.float32) -> torch.Tensor:
    """Homogeneous pixel coordinates (3, H*W): u, v, 1."""
    v, u = torch.meshgrid(torch.arange(h, device=device, dtype=dtype),
                          torch.arange(w, device=device, dtype=dtype), indexing="ij")
    return torch.stack([u.reshape(-1), v.reshape(-1), torch.ones(h * w, device=device,
                                                                 dtype=dtype)])


def backproject(depth: torch.Tensor, K_inv: torch.Tensor) -> torch.Tensor:
    """depth (B, 1, H, W), K_inv (B, 3, 3) -> camera points (B, 3, H*W)."""
    b, _, h, w = depth.shape
    rays = K_inv @ pixel_grid(h, w, depth.device, depth.dtype)[None]
    return rays * depth.reshape(b, 1, -1)


def project(points: torch.Tensor, K: torch.Tensor, eps: float = 1e-6
            ) -> tuple[torch.Tensor, torch.Tensor]:
    """Camera points (B, 3, N) -> pixel coordinates (B, 2, N) and depths (B, N)."""
    p = K @ points
    z = p[:, 2]
    return p[:, :2] / z.clamp(min=eps)[:, None], z


def relative_pose(T_world_src: torch.Tensor, T_world_tgt: torch.Tensor) -> torch.Tensor:
    """(B, 4, 4) transform taking target-camera points to source-camera points."""
    return torch.linalg.inv(T_world_src) @ T_world_tgt


def inverse_warp(source: torch.Tensor, depth: torch.Tensor, K: torch.Tensor,
                 T_src_tgt: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Synthesise the target view from ``source`` with the target's depth.

    source (B, C, H, W); depth (B, 1, H, W) of the target; K (B, 3, 3);
    T_src_tgt (B, 4, 4). Returns the warped image (B, C, H, W) and a validity
    mask (B, 1, H, W): 1 where the point projects inside the source, in front.
    """
    b, _, h, w = depth.shape
    X = backproject(depth, torch.linalg.inv(K))
    Xs = T_src_tgt[:, :3, :3] @ X + T_src_tgt[:, :3, 3:]
    uv, z = project(Xs, K)
    gx = 2 * uv[:, 0] / max(w - 1, 1) - 1
    gy = 2 * uv[:, 1] / max(h - 1, 1) - 1
    grid = torch.stack([gx, gy], -1).reshape(b, h, w, 2)
    warped = F.grid_sample(source, grid, mode="bilinear", padding_mode="zeros",
                           align_corners=True)
    tol = 1e-6  # border pixels map to +-1 up to rounding
    valid = (gx.abs() <= 1 + tol) & (gy.abs() <= 1 + tol) & (z > 1e-3)
    return warped, valid.reshape(b, 1, h, w).to(source.dtype)


def n_depth(depth: torch.Tensor, K: torch.Tensor, M: torch.Tensor) -> torch.Tensor:
    """N_depth (B, 3, H, W): depth (B, 1, H, W) back-projected and mapped by the
    cam-to-NOCS similarities M (B, 4, 4) (draco_cli.canon)."""
    b, _, h, w = depth.shape
    X = backproject(depth, torch.linalg.inv(K))
    return (M[:, :3, :3] @ X + M[:, :3, 3:]).reshape(b, 3, h, w)
