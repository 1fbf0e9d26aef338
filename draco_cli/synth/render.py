"""Ray-cast renderer (Open3D RaycastingScene, CPU) for DRACO-Synth views.

We build the rays ourselves in the OpenCV convention (pixel centres at
integers) rather than with ``create_rays_pinhole``, whose rays go through
pixel centres at +0.5. Ray directions are scaled to camera z = 1, so a hit's
``t_hit`` is its z-depth. Ground truth (mask, depth, NOCS) comes from one
ray per pixel centre; the RGB is supersampled (s x s rays per pixel)
and averaged against the background, which anti-aliases edges and texture.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera import look_at, pixel_grid, pixel_rays, project
from .mesh import vertex_normals
from .shading import Appearance, shade
from .shape import ShapeInstance

# A keypoint is visible when the first surface hit toward it lies no more
# than this (in units of the diagonal) in front of it.
KEYPOINT_TOLERANCE = 0.02


@dataclass
class View:
    rgb: np.ndarray        # (H, W, 3) uint8
    mask: np.ndarray       # (H, W) bool
    depth: np.ndarray      # (H, W) float32 z-depth, 0 outside the mask
    nocs: np.ndarray       # (H, W, 3) float32 in [0, 1], 0 outside the mask
    keypoints: np.ndarray  # (K, 3) u, v, visible


def helical_path(rng: np.random.Generator, n_views: int, diagonal: float, K: np.ndarray,
                 width: int, height: int, corners: np.ndarray) -> np.ndarray:
    """(V, 4, 4) T_world_cam on a helix around the origin, object fully in frame.

    One azimuth turn (random start and direction) while the elevation ramps
    up; the distance breathes a little and is jittered per view; the camera
    looks at a point jittered around the centre. corners (8, 3) is the
    object's bounding box, kept inside the image with a margin.
    """
    az0 = rng.uniform(0, 2 * np.pi)
    direction = rng.choice([-1.0, 1.0])
    el0, el1 = np.radians(rng.uniform(3, 15)), np.radians(rng.uniform(30, 50))
    half_fov = np.arctan(min(width / K[0, 0], height / K[1, 1]) / 2)
    # Start inside the bounding sphere's distance (elongated objects fill
    # less than their sphere) and back off until the box fits.
    base = (diagonal / 2) / np.sin(half_fov) * rng.uniform(0.72, 0.95)
    phase = rng.uniform(0, 2 * np.pi)
    poses = []
    for k in range(n_views):
        f = k / max(n_views - 1, 1)
        az = az0 + direction * 2 * np.pi * k / n_views
        el = el0 + (el1 - el0) * f
        dist = base * (1 + 0.06 * np.sin(2 * np.pi * f * 2 + phase)) * rng.uniform(0.98, 1.02)
        target = rng.normal(0, 0.02 * diagonal, 3)
        for _ in range(20):  # back off until the whole box is in the frame
            eye = target + dist * np.array([np.cos(el) * np.sin(az), np.sin(el),
                                            np.cos(el) * np.cos(az)])
            T = look_at(eye, target)
            uv, z = project(corners, K, T)
            m = 2.0
            if (z > 0).all() and (uv[:, 0] >= m).all() and (uv[:, 0] <= width - 1 - m).all() \
                    and (uv[:, 1] >= m).all() and (uv[:, 1] <= height - 1 - m).all():
                break
            dist *= 1.05
        poses.append(T)
    return np.array(poses)


def _rays(K: np.ndarray, T_world_cam: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """float32 rays (N, 6) through pixel coordinates uv (N, 2)."""
    return pixel_rays(K, T_world_cam, uv).astype(np.float32)


def _edges(label: np.ndarray, depth: np.ndarray, step: float) -> np.ndarray:
    """(H, W) bool: pixels whose 4-neighbours differ in label or jump in depth."""
    pl = np.pad(label, 1, mode="edge")
    pd = np.pad(depth, 1, mode="edge")
    h, w = label.shape
    edge = np.zeros((h, w), bool)
    for dy, dx in ((0, 1), (2, 1), (1, 0), (1, 2)):  # 4-neighbourhood
        edge |= pl[dy:dy + h, dx:dx + w] != label
        edge |= np.abs(pd[dy:dy + h, dx:dx + w] - depth) > step
    return edge


def box_corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(8, 3) corners of the axis-aligned box [lo, hi]."""
    idx = np.array([[i >> 2 & 1, i >> 1 & 1, i & 1] for i in range(8)])
    return np.where(idx == 1, hi, lo)


class Renderer:
    """Renders one instance from many cameras; holds its ray-casting scene."""

    def __init__(self, shape: ShapeInstance, appearance: Appearance, supersample: int = 2,
                 threads: int = 0):
        import open3d as o3d  # heavy; imported only by the renderer

        self._o3d = o3d
        self.shape = shape
        self.app = appearance
        self.ss = supersample
        self.threads = threads
        mesh = o3d.t.geometry.TriangleMesh()
        mesh.vertex.positions = o3d.core.Tensor(shape.vertices.astype(np.float32))
        mesh.triangle.indices = o3d.core.Tensor(shape.triangles.astype(np.int32))
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(mesh)
        self.vnormals = vertex_normals(shape.vertices, shape.triangles)
        a, b, c = (shape.vertices[shape.triangles[:, i]] for i in range(3))
        fn = np.cross(b - a, c - a)
        self.fnormals = fn / np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-12)

    # -------------------------------------------------------------- ray casting
    def _cast(self, rays: np.ndarray) -> dict[str, np.ndarray]:
        out = self.scene.cast_rays(self._o3d.core.Tensor(np.ascontiguousarray(rays, np.float32)),
                                   nthreads=self.threads)
        return {k: out[k].numpy() for k in ("t_hit", "primitive_ids", "primitive_uvs")}

    def _normals(self, prim: np.ndarray, uvs: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """Interpolated unit normals (N, 3) at hits, turned to face the ray."""
        tri = self.shape.triangles[prim]
        w = np.stack([1 - uvs[:, 0] - uvs[:, 1], uvs[:, 0], uvs[:, 1]], -1)
        n = np.einsum("nk,nkd->nd", w, self.vnormals[tri])
        bad = np.linalg.norm(n, axis=1) < 1e-6
        n[bad] = self.fnormals[prim[bad]]
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        fn = self.fnormals[prim].copy()
        # Face normals are oriented toward the camera; the smooth normal must
        # agree with its face, and falls back to it where it still faces away.
        fn[np.sum(fn * dirs, axis=1) > 0] *= -1
        n[np.sum(n * fn, axis=1) < 0] *= -1
        away = np.sum(n * dirs, axis=1) > 0
        n[away] = fn[away]
        return n

    # -------------------------------------------------------------- one view
    def render(self, K: np.ndarray, T_world_cam: np.ndarray, background: np.ndarray) -> View:
        """Render one view. background (H, W, 3) float in [0, 1] (sRGB)."""
        h, w = background.shape[:2]
        d = self.shape.diagonal
        # Ground truth and first colour from one ray per pixel centre.
        rays = _rays(K, T_world_cam, pixel_grid(w, h).reshape(-1, 2))
        hit = self._cast(rays)
        t = hit["t_hit"]
        mask = np.isfinite(t)
        depth = np.where(mask, t, 0.0).astype(np.float32)
        pts = rays[:, :3] + rays[:, 3:] * depth[:, None]
        nocs = np.where(mask[:, None], pts / d + 0.5, 0.0).astype(np.float32)
        color = background.reshape(-1, 3).astype(np.float64)
        label = np.zeros(h * w, np.int32)
        idx = np.flatnonzero(mask)
        if len(idx):
            color[idx], label[idx] = self._shade(rays[idx], t[idx], hit["primitive_ids"][idx],
                                                 hit["primitive_uvs"][idx], K[0, 0])
        # Supersample only where the picture has edges: silhouettes, material
        # boundaries and depth steps. Textures are filtered analytically.
        edge = _edges(label.reshape(h, w), depth.reshape(h, w), 0.03 * d)
        e = np.flatnonzero(edge)
        s = self.ss
        if s > 1 and len(e):
            offs = np.array([((i + 0.5) / s - 0.5, (j + 0.5) / s - 0.5)
                             for j in range(s) for i in range(s)])
            uv = np.stack([e % w, e // w], -1)[:, None, :] + offs[None]
            srays = _rays(K, T_world_cam, uv.reshape(-1, 2))
            sh = self._cast(srays)
            sub = np.repeat(background.reshape(-1, 3)[e], s * s, axis=0).astype(np.float64)
            sm = np.isfinite(sh["t_hit"])
            if sm.any():
                sub[sm] = self._shade(srays[sm], sh["t_hit"][sm], sh["primitive_ids"][sm],
                                      sh["primitive_uvs"][sm], K[0, 0] * s)[0]
            color[e] = sub.reshape(len(e), s * s, 3).mean(axis=1)
        rgb8 = np.clip(color * 255 + 0.5, 0, 255).astype(np.uint8).reshape(h, w, 3)
        kps = self._keypoints(K, T_world_cam, w, h)
        return View(rgb8, mask.reshape(h, w), depth.reshape(h, w), nocs.reshape(h, w, 3), kps)

    def _shade(self, rays: np.ndarray, t: np.ndarray, prim: np.ndarray, uvs: np.ndarray,
               focal: float) -> tuple[np.ndarray, np.ndarray]:
        """sRGB colours (N, 3) in [0, 1] and material ids (N,) of the hits of rays (N, 6).

        focal: focal length in pixels of this sampling rate (for footprints).
        """
        dirs = rays[:, 3:].astype(np.float64)
        pts = rays[:, :3] + dirs * t[:, None]
        prim = prim.astype(np.int64)
        n = self._normals(prim, uvs, dirs)
        view = -dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
        d = self.shape.diagonal
        mat = self.shape.materials(self.shape.part_ids[prim], pts, n)
        # Footprint of a pixel on the surface, widened at grazing angles.
        cos = np.clip(np.abs(np.sum(n * view, axis=1)), 0.25, 1)
        fp = t / (focal * d) / cos
        # Shadow rays toward the key light, from just above the surface.
        shadow_rays = np.concatenate([pts + n * (2e-3 * d),
                                      np.broadcast_to(self.app.key_dir, pts.shape)], 1)
        occluded = self.scene.test_occlusions(
            self._o3d.core.Tensor(shadow_rays.astype(np.float32)), nthreads=self.threads).numpy()
        lin = shade(self.app, mat, pts / d, n, view, 1.0 - occluded.astype(np.float64), fp)
        return np.clip(lin, 0, 1) ** (1 / 2.2), mat  # linear -> display (gamma 2.2)

    def _keypoints(self, K: np.ndarray, T_world_cam: np.ndarray, w: int, h: int) -> np.ndarray:
        """(K, 3): pixel u, v and visibility (inside the image and not occluded)."""
        kp = self.shape.keypoints
        uv, z = project(kp, K, T_world_cam)
        eye = T_world_cam[:3, 3]
        dirs = kp - eye
        dist = np.linalg.norm(dirs, axis=1)
        rays = np.concatenate([np.broadcast_to(eye, kp.shape), dirs / dist[:, None]], 1)
        t = self._cast(rays)["t_hit"]
        unoccluded = ~(t < dist - KEYPOINT_TOLERANCE * self.shape.diagonal)
        inside = (uv[:, 0] >= -0.5) & (uv[:, 0] <= w - 0.5) & (uv[:, 1] >= -0.5) \
            & (uv[:, 1] <= h - 0.5) & (z > 0)
        return np.column_stack([uv, (inside & unoccluded).astype(np.float64)])
