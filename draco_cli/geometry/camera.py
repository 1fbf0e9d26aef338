"""Pinhole camera geometry (OpenCV convention, pixel centres at integers).

x right, y down, z forward; depth is z-depth; poses are camera-to-world
4x4 matrices ``T_world_cam``. A centred principal point is ((W-1)/2, (H-1)/2)
(docs/CONVENTIONS.md, Camera). Pure maths on arrays; reading intrinsics files
and the named cameras are in draco_cli.geometry.intrinsics.
"""
from __future__ import annotations

import numpy as np


def intrinsics_from_fov(width: int, height: int, fov_x_deg: float) -> np.ndarray:
    """(3, 3) K with square pixels, horizontal field of view fov_x, centred principal point."""
    if width <= 0 or height <= 0:
        raise ValueError("image size must be positive")
    if not 0 < fov_x_deg < 180:
        raise ValueError("field of view must be in (0, 180) degrees")
    f = 0.5 * width / np.tan(np.radians(fov_x_deg) / 2)
    return np.array([[f, 0.0, (width - 1) / 2], [0.0, f, (height - 1) / 2], [0.0, 0.0, 1.0]])


def look_at(eye: np.ndarray, target: np.ndarray, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """(4, 4) T_world_cam of an OpenCV camera at eye (3,) looking at target (3,).

    Image "up" follows ``up`` (world +y by default): the camera's y axis
    (image down) is as close to -up as the viewing direction allows.
    """
    eye = np.asarray(eye, float)
    z = np.asarray(target, float) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, float))
    nx = np.linalg.norm(x)
    if nx < 1e-9:
        raise ValueError("viewing direction is parallel to the up vector")
    x /= nx
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def pixel_grid(width: int, height: int, offsets=((0.0, 0.0),)) -> np.ndarray:
    """Pixel coordinates (H*s, W*s, 2) as (u, v), sub-pixel offsets interleaved.

    ``offsets`` is a list of s*s (du, dv) offsets, row-major over an s x s
    block; with the default, the pixel centres (H, W, 2).
    """
    offsets = np.asarray(offsets, float)
    s = int(round(np.sqrt(len(offsets))))
    if s * s != len(offsets):
        raise ValueError("offsets must form a square block")
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    block = offsets.reshape(s, s, 2)
    uu = u[:, None, :, None] + block[None, :, None, :, 0]
    vv = v[:, None, :, None] + block[None, :, None, :, 1]
    return np.stack([uu, vv], -1).reshape(height * s, width * s, 2)


def pixel_rays(K: np.ndarray, T_world_cam: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Rays (..., 6) = origin, direction in world; direction has camera z = 1.

    With that scaling, the ray parameter of a hit is its z-depth.
    """
    d_cam = np.stack([(uv[..., 0] - K[0, 2]) / K[0, 0], (uv[..., 1] - K[1, 2]) / K[1, 1],
                      np.ones(uv.shape[:-1], uv.dtype)], -1)
    d_world = d_cam @ T_world_cam[:3, :3].T
    origin = np.broadcast_to(T_world_cam[:3, 3], d_world.shape)
    return np.concatenate([origin, d_world], -1)


def project(points_world: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) -> pixel coordinates (N, 2) and z-depths (N,)."""
    T_cam_world = np.linalg.inv(T_world_cam)
    pc = points_world @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]
    z = pc[:, 2]
    uv = (pc[:, :2] / z[:, None]) * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
    return uv, z


def backproject(depth: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Depth map (H, W) -> camera-frame points (H, W, 3); zero depth gives zero points."""
    h, w = depth.shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    x = (u - K[0, 2]) / K[0, 0] * depth
    y = (v - K[1, 2]) / K[1, 1] * depth
    return np.stack([x, y, depth.astype(np.float64)], -1)


def transform(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a (4, 4) rigid / similarity transform to points (..., 3)."""
    return points @ T[:3, :3].T + T[:3, 3]
