"""Framing randomization: field of view, object size and position, truncation, roll.

Every DRACO-Synth view of the first generator shows the object centred and
mid-sized; a network trained on that learns "the object is in the middle".
Here each instance gets its own field of view and each view its own framing:
the object's projected size from about 15 % to beyond 100 % of the frame's
shorter side, its centre anywhere in the frame, a share of views cut by the
image border, and a camera roll. Size, position and roll follow smooth
random curves along the helical path plus a little jitter, so neighbouring
views (the training triplets) stay close while an instance's 50 views cover
the range.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.camera import intrinsics_from_fov, look_at

FOV_X_RANGE_DEG = (36.0, 62.0)   # horizontal field of view per instance
SIZE_RANGE = (0.15, 1.0)         # projected size / shorter image side, log-uniform
TRUNCATED_SHARE = 0.2            # views whose centre may sit so near the border that it cuts
ROLL_SD_DEG = 8.0                # camera roll (tilted hand-held shots)
# Camera elevation over the helix (degrees): start drawn from the first range, end from
# the second. Airplanes are also seen from below (in flight); not over a ground plane.
ELEVATION_DEG = {"car": ((2.0, 12.0), (25.0, 45.0)), "airplane": ((-35.0, 5.0), (15.0, 45.0)),
                 "grounded": ((2.0, 12.0), (25.0, 45.0))}
LETTERBOX_SHARE = 0.12           # views with blank bands, as the runtime letterbox makes


@dataclass(frozen=True)
class Framing:
    """One view's framing: projected size fraction, centre offset (pixels), roll (rad)."""

    size: float
    centre: tuple[float, float]
    roll: float


def sample_fov(rng: np.random.Generator) -> float:
    """Horizontal field of view (degrees) of one instance's camera."""
    return float(rng.uniform(*FOV_X_RANGE_DEG))


def instance_K(rng: np.random.Generator, width: int, height: int) -> np.ndarray:
    """(3, 3) intrinsics of one instance: square pixels, centred, random field of view."""
    return intrinsics_from_fov(width, height, sample_fov(rng))


def _smooth_curve(rng: np.random.Generator, n: int, cycles: float = 2.0) -> np.ndarray:
    """(n,) a smooth random curve in [-1, 1] over n views (sum of three random sines)."""
    t = np.arange(n) / max(n, 1)
    freq = rng.uniform(0.5, cycles, 3)
    phase = rng.uniform(0, 2 * np.pi, 3)
    amp = rng.dirichlet(np.ones(3))
    return np.clip((amp[:, None] * np.sin(2 * np.pi * freq[:, None] * t + phase[:, None])
                    ).sum(0) * 1.6, -1, 1)


def sample_framings(rng: np.random.Generator, n_views: int, width: int, height: int
                    ) -> list[Framing]:
    """Framing of each of n_views views: smooth curves over the path plus jitter."""
    lo, hi = np.log(SIZE_RANGE[0]), np.log(SIZE_RANGE[1])
    # Median about half the frame; some instances come mostly close, some mostly far
    # (real photo sets do); a truncated share goes beyond the frame.
    log_size = np.log(0.55) + 0.75 * _smooth_curve(rng, n_views) + rng.normal(0, 0.05, n_views)
    log_size += rng.uniform(-0.3, 0.3)
    sizes = np.exp(np.clip(log_size, lo, hi + np.log(1.35)))
    px, py = _smooth_curve(rng, n_views, 3.0), _smooth_curve(rng, n_views, 3.0)
    roll = np.radians(ROLL_SD_DEG) * _smooth_curve(rng, n_views) + rng.normal(0, 0.02, n_views)
    truncated = rng.random(n_views) < TRUNCATED_SHARE
    short = min(width, height)
    out = []
    for k in range(n_views):
        half = sizes[k] * short / 2
        # Centre range that keeps the object inside (or, for a truncated view,
        # lets up to about half of it leave the frame).
        keep = 0.1 * half if truncated[k] else half
        rx, ry = max(0.0, width / 2 - keep), max(0.0, height / 2 - keep)
        out.append(Framing(float(sizes[k]), (float(px[k] * rx), float(py[k] * ry)),
                           float(roll[k])))
    return out


def _rotation_taking(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(3, 3) the smallest rotation taking unit vector a (3,) to unit vector b (3,)."""
    v = np.cross(a, b)
    c = float(a @ b)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1 + c)


def _roll(angle: float) -> np.ndarray:
    """(3, 3) rotation about the camera's optical (z) axis."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def framed_pose(direction: np.ndarray, points: np.ndarray, K: np.ndarray, width: int,
                height: int, framing: Framing, min_distance: float) -> np.ndarray:
    """(4, 4) T_world_cam seeing the object from ``direction`` with the given framing.

    direction (3,) unit vector from the object centre (world origin) to the
    camera; points (N, 3) on the object (e.g. mesh vertices). The distance
    makes their projected extent (the larger side) equal framing.size times
    the shorter image side; then the camera turns so the origin lands at the
    principal point plus framing.centre, and rolls about its axis.
    """
    short = min(width, height)
    # Extent at a trial distance; extent ~ 1/distance once the camera is outside the object.
    dist = 4.0 * np.linalg.norm(points, axis=1).max()
    T0 = look_at(dist * direction, np.zeros(3))
    pc = (points - T0[:3, 3]) @ T0[:3, :3]
    uv = pc[:, :2] / pc[:, 2:3] * [K[0, 0], K[1, 1]]
    extent = float(np.ptp(uv, axis=0).max())
    dist = max(dist * extent / (framing.size * short), min_distance)
    T = look_at(dist * direction, np.zeros(3))
    du, dv = framing.centre
    ray = np.array([du / K[0, 0], dv / K[1, 1], 1.0])   # where the centre should appear
    ray /= np.linalg.norm(ray)
    R = T[:3, :3] @ _roll(framing.roll) @ _rotation_taking(ray, np.array([0.0, 0.0, 1.0]))
    T[:3, :3] = R
    return T


def framed_path(rng: np.random.Generator, n_views: int, diagonal: float, K: np.ndarray,
                width: int, height: int, points: np.ndarray, elevation: str = "car"
                ) -> np.ndarray:
    """(V, 4, 4) T_world_cam on a helix around the object, each view framed at random.

    One azimuth turn (random start and direction) with the elevation ramping
    over ELEVATION_DEG[elevation], like the first generator's path, but the
    framing comes from sample_framings instead of "centred, fully in view".
    """
    az0 = rng.uniform(0, 2 * np.pi)
    sign = rng.choice([-1.0, 1.0])
    first, last = ELEVATION_DEG[elevation]
    el0, el1 = np.radians(rng.uniform(*first)), np.radians(rng.uniform(*last))
    framings = sample_framings(rng, n_views, width, height)
    # Never inside (or grazing) the object: the camera stays beyond its bounding sphere.
    min_distance = 0.75 * diagonal
    poses = []
    for k, fr in enumerate(framings):
        f = k / max(n_views - 1, 1)
        az = az0 + sign * 2 * np.pi * k / n_views
        el = el0 + (el1 - el0) * f
        direction = np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])
        poses.append(framed_pose(direction, points, K, width, height, fr, min_distance))
    return np.array(poses)


def letterbox_bands(rng: np.random.Generator, width: int, height: int) -> np.ndarray | None:
    """(H, W) bool blank bands (top and bottom, or left and right) in a share of views.

    The runtime letterboxes a 3:2 photo into the square network input with
    zero bands; training views get such bands too, with what they cover
    taken out of the ground truth. None for the other views.
    """
    if rng.random() >= LETTERBOX_SHARE:
        return None
    aspect = float(rng.choice([4 / 3, 3 / 2, 16 / 9]))
    bands = np.zeros((height, width), bool)
    if rng.random() < 0.75:   # landscape photo: bands top and bottom
        inner = int(round(height / aspect))
        top = (height - inner) // 2
        bands[:top], bands[top + inner:] = True, True
    else:
        inner = int(round(width / aspect))
        left = (width - inner) // 2
        bands[:, :left], bands[:, left + inner:] = True, True
    return bands
