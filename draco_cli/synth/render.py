"""Ray-cast renderer (Open3D RaycastingScene, CPU) for DRACO-Synth views.

We build the rays ourselves in the OpenCV convention (pixel centres at
integers) rather than with ``create_rays_pinhole``, whose rays go through
pixel centres at +0.5. Ray directions are scaled to camera z = 1, so a hit's
``t_hit`` is its z-depth. Ground truth (mask, depth, NOCS) comes from one
ray per pixel centre. The RGB is supersampled where it has high-contrast
edges (silhouettes, material boundaries, depth steps), with a quincunx
filter whose corner samples neighbouring pixels share; the procedural
texture is filtered analytically over each pixel's footprint, so smooth
pixels need one ray. Work is limited to the box around the object's projected
convex hull.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from ..geometry.camera import look_at, pixel_grid, pixel_rays, project
from ..geometry.boxes import box_corners as posed_box_corners
from .mesh import vertex_normals
from .scene import Scene, contact_shadow, environment, fresnel, ground_colour, reflection
from .shading import Appearance, shade
from .shape import METAL, RIM, ShapeInstance

# A keypoint is visible when the first surface hit toward it lies no more
# than this (in units of the diagonal) in front of it.
KEYPOINT_TOLERANCE = 0.02
# Edge pixels are supersampled only where the colour jumps by more than this
# (display units, 0..1) to a neighbour: low-contrast edges do not alias visibly.
AA_CONTRAST = 0.05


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
    backoff = 1.04 ** np.arange(40)  # candidate distances, nearest first
    for k in range(n_views):
        f = k / max(n_views - 1, 1)
        az = az0 + direction * 2 * np.pi * k / n_views
        el = el0 + (el1 - el0) * f
        dist = base * (1 + 0.06 * np.sin(2 * np.pi * f * 2 + phase)) * rng.uniform(0.98, 1.02)
        target = rng.normal(0, 0.02 * diagonal, 3)
        out = np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])
        # Backing off along the viewing ray keeps the rotation: project the
        # box for all candidate distances at once and take the first that fits.
        T = look_at(target + dist * out, target)
        R = T[:3, :3]
        pc = (corners - target) @ R                        # (8, 3), camera axes at the target
        z = pc[None, :, 2] + (dist * backoff)[:, None]     # camera sits at -dist along its z
        uv = np.stack([K[0, 0] * pc[None, :, 0] / z + K[0, 2],
                       K[1, 1] * pc[None, :, 1] / z + K[1, 2]], -1)
        m = 2.0
        fits = (z > 0).all(1) & (uv[..., 0] >= m).all(1) & (uv[..., 0] <= width - 1 - m).all(1) \
            & (uv[..., 1] >= m).all(1) & (uv[..., 1] <= height - 1 - m).all(1)
        j = int(np.argmax(fits)) if fits.any() else len(backoff) - 1
        T[:3, 3] = target + dist * backoff[j] * out
        poses.append(T)
    return np.array(poses)


def _rays(K: np.ndarray, T_world_cam: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """float32 rays (N, 6) through pixel coordinates uv (N, 2)."""
    return pixel_rays(K.astype(np.float32), T_world_cam.astype(np.float32),
                      uv.astype(np.float32)).astype(np.float32, copy=False)


@lru_cache(maxsize=16)
def _grid(w: int, h: int) -> np.ndarray:
    """(h * w, 2) float32 pixel centres (u, v) of a w x h image, row by row (read-only:
    shared by every view of that size)."""
    grid = pixel_grid(w, h).reshape(-1, 2).astype(np.float32)
    grid.flags.writeable = False
    return grid


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot products (N,) of (N, 3) arrays.

    For float32 the three products summed left to right give einsum's bits
    (checked on millions of rows) at half its cost; einsum for the rest,
    whose float64 sums it rounds differently.
    """
    if a.dtype == b.dtype == np.float32:
        return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2]
    return np.einsum("ij,ij->i", a, b)


def _hull_points(vertices: np.ndarray) -> np.ndarray:
    """(M, 3) the vertices on the convex hull of vertices (V, 3), or all of them when
    Open3D's hull fails (a flat mesh): their projection bounds the silhouette."""
    o3d = import_open3d()
    try:
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(vertices.astype(np.float64)))
        _, index = cloud.compute_convex_hull()
        hull = vertices[np.unique(np.asarray(index))]
    except RuntimeError:
        return vertices
    return hull if len(hull) >= 4 else vertices


def _edges(label: np.ndarray, depth: np.ndarray, step: float) -> np.ndarray:
    """(H, W) bool: pixels whose 4-neighbours differ in label or jump in depth."""
    pl = np.pad(label, 1)
    pd = np.pad(depth, 1)
    h, w = label.shape
    edge = np.zeros((h, w), bool)
    for dy, dx in ((0, 1), (2, 1), (1, 0), (1, 2)):  # 4-neighbourhood
        edge |= pl[dy:dy + h, dx:dx + w] != label
        edge |= np.abs(pd[dy:dy + h, dx:dx + w] - depth) > step
    return edge


def import_open3d():
    """The open3d module, imported without its visualization package when first loaded.

    open3d/__init__.py imports open3d.visualization, which imports Dash and
    Plotly: about 0.6 s of each render worker's start-up, for a renderer that
    uses only open3d.core and open3d.t.geometry. A placeholder stands in for
    it during the import and is removed afterwards, so that a later
    ``import open3d.visualization`` loads the real package.
    """
    import sys
    import types

    if "open3d" in sys.modules:
        import open3d
        return open3d
    name = "open3d.visualization"
    placeholder = types.ModuleType(name)
    sys.modules[name] = placeholder
    try:
        import open3d
    finally:
        if sys.modules.get(name) is placeholder:
            del sys.modules[name]
    if getattr(open3d, "visualization", None) is placeholder:
        del open3d.visualization
    return open3d


def _unique_ids(ids: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """np.unique(ids, return_inverse=True) for int ids (P, 4) in [0, n), by marking a
    table of n instead of sorting: sorted unique ids (U,) and inverse (P, 4)."""
    seen = np.zeros(n, bool)
    seen[ids] = True
    unique = np.flatnonzero(seen)
    slot = np.empty(n, np.intp)
    slot[unique] = np.arange(len(unique))
    return unique, slot[ids]


def box_corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(8, 3) corners of the axis-aligned box [lo, hi] (order of pose.box_corners)."""
    return posed_box_corners(np.eye(3), (lo + hi) / 2, hi - lo)


class Renderer:
    """Renders one instance from many cameras; holds its ray-casting scene."""

    def __init__(self, shape: ShapeInstance, appearance: Appearance, antialias: bool = True,
                 threads: int = 0, surroundings: Scene | None = None):
        o3d = import_open3d()  # heavy; imported only by the renderer
        self._o3d = o3d
        self.shape = shape
        self.app = appearance
        # Ground, shadows and reflections (synth/scene.py); None: the object floats
        # over its background, as in the first generator.
        self.surroundings = surroundings
        self._env = None
        f0 = np.full(len(appearance.albedo), 0.05, np.float32)
        f0[[RIM, METAL]] = 0.5   # chrome and bare metal mirror even head-on
        self._f0 = f0
        self.antialias = antialias
        self.threads = threads
        mesh = o3d.t.geometry.TriangleMesh()
        mesh.vertex.positions = o3d.core.Tensor(shape.vertices.astype(np.float32))
        mesh.triangle.indices = o3d.core.Tensor(shape.triangles.astype(np.int32))
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(mesh)
        # The view's work box comes from these points: the hull's projection bounds the
        # silhouette more tightly than the bounding box's (a quarter to half fewer pixels).
        self.outline = _hull_points(shape.vertices)
        # Per-triangle corner normals (T, 3, 3) and face normals (T, 3), float32
        # like the rays: shading is the renderer's hot loop.
        self.corner_normals = vertex_normals(shape.vertices, shape.triangles)[
            shape.triangles].astype(np.float32)
        a, b, c = (shape.vertices[shape.triangles[:, i]] for i in range(3))
        fn = np.cross(b - a, c - a)
        self.fnormals = (fn / np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-12)
                         ).astype(np.float32)

    # -------------------------------------------------------------- ray casting
    def _cast(self, rays: np.ndarray) -> dict[str, np.ndarray]:
        out = self.scene.cast_rays(self._o3d.core.Tensor(np.ascontiguousarray(rays, np.float32)),
                                   nthreads=self.threads)
        return {k: out[k].numpy() for k in ("t_hit", "primitive_ids", "primitive_uvs")}

    def _normals(self, prim: np.ndarray, uvs: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """Interpolated unit normals (N, 3) at hits, turned to face the ray."""
        cn = self.corner_normals[prim]
        u, v = uvs[:, 0:1], uvs[:, 1:2]
        n = cn[:, 0] * (1 - u - v) + cn[:, 1] * u + cn[:, 2] * v
        fn = self.fnormals[prim]
        # Face normals are oriented toward the camera; the smooth normal must
        # agree with its face, and falls back to it where it still faces away
        # or is undefined.
        # Sign flips in place (multiplying by -1 or 1, as before, is exact).
        np.negative(fn, out=fn, where=(_dot(fn, dirs) > 0)[:, None])
        np.negative(n, out=n, where=(_dot(n, fn) < 0)[:, None])
        length = np.sqrt(_dot(n, n))
        bad = (_dot(n, dirs) > 0) | (length < 1e-6)
        n /= np.maximum(length, 1e-12)[:, None]
        n[bad] = fn[bad]
        return n

    # -------------------------------------------------------------- one view
    def render(self, K: np.ndarray, T_world_cam: np.ndarray, background: np.ndarray) -> View:
        """Render one view. background (H, W, 3) float in [0, 1] (sRGB)."""
        H, W = background.shape[:2]
        d = self.shape.diagonal
        sur = self.surroundings
        if sur is not None:
            if sur.ground is not None:
                background = self.paint_ground(K, T_world_cam, background)
            self._env = environment(background, T_world_cam, sur.env_blur, sur.ground)
        # Work inside the box around the projection of the object's convex hull (plus a
        # margin): outside it every ray misses.
        x0, y0, x1, y1 = self._roi(K, T_world_cam, W, H)
        w, h = x1 - x0, y1 - y0
        grid = _grid(w, h) + np.array([x0, y0], np.float32)   # integers: exact in float32
        # Ground truth and first colour from one ray per pixel centre.
        rays = _rays(K, T_world_cam, grid)
        # One cast for the pixels and the keypoints' visibility rays (each ray's hit is
        # its own: the batch does not change it).
        kp_rays, kp_dist = self._keypoint_rays(T_world_cam)
        hit = self._cast(np.concatenate([rays, kp_rays.astype(np.float32)]))
        kp_t = hit["t_hit"][len(rays):]
        hit = {k: v[:len(rays)] for k, v in hit.items()}
        t = hit["t_hit"]
        mask = np.isfinite(t)
        depth = np.where(mask, t, 0.0).astype(np.float32)
        pts = rays[:, :3] + rays[:, 3:] * depth[:, None]
        nocs = np.where(mask[:, None], pts / d + 0.5, 0.0).astype(np.float32)
        bg = background[y0:y1, x0:x1].reshape(-1, 3)
        color = bg.astype(np.float32)
        label = np.zeros(h * w, np.int32)
        idx = np.flatnonzero(mask)
        surf = self._surface(rays[idx], t[idx], hit["primitive_ids"][idx],
                             hit["primitive_uvs"][idx])
        label[idx] = surf[-1]
        color[idx] = self._color(*surf, t[idx], np.full(len(idx), K[0, 0]))
        if self.antialias:
            self._antialias(color.reshape(h, w, 3), label.reshape(h, w), depth.reshape(h, w),
                            bg.reshape(h, w, 3), (x0, y0), K, T_world_cam)
        rgb = background.astype(np.float32)
        rgb[y0:y1, x0:x1] = color.reshape(h, w, 3)
        full_mask = np.zeros((H, W), bool)
        full_mask[y0:y1, x0:x1] = mask.reshape(h, w)
        full_depth = np.zeros((H, W), np.float32)
        full_depth[y0:y1, x0:x1] = depth.reshape(h, w)
        full_nocs = np.zeros((H, W, 3), np.float32)
        full_nocs[y0:y1, x0:x1] = nocs.reshape(h, w, 3)
        rgb8 = np.clip(rgb * 255 + 0.5, 0, 255).astype(np.uint8)
        kps = self._keypoints(K, T_world_cam, W, H, kp_t, kp_dist)
        return View(rgb8, full_mask, full_depth, full_nocs, kps)

    def _antialias(self, img: np.ndarray, label: np.ndarray, depth: np.ndarray,
                   bg: np.ndarray, origin: tuple[int, int], K: np.ndarray,
                   T_world_cam: np.ndarray) -> None:
        """Quincunx supersampling of high-contrast edge pixels, in place.

        img (h, w, 3) centre-sampled colours; label (h, w) material ids (0 =
        background); depth (h, w); bg (h, w, 3) the background. Edge pixels
        (a label change or depth step to a 4-neighbour) whose colour differs
        from a neighbour by more than AA_CONTRAST become 1/2 centre + 1/8 of
        each pixel corner. Corners are shared with the neighbouring pixels,
        so a band of edge pixels costs about two extra rays per pixel.
        """
        h, w = label.shape
        edge = _edges(label, depth, 0.03 * self.shape.diagonal)
        lum = img @ np.array([0.299, 0.587, 0.114], np.float32)   # contrast on luma
        pad = np.pad(lum, 1, mode="edge")
        contrast = np.zeros((h, w), np.float32)
        for dy, dx in ((0, 1), (2, 1), (1, 0), (1, 2)):
            contrast = np.maximum(contrast, np.abs(pad[dy:dy + h, dx:dx + w] - lum))
        r, c = np.nonzero(edge & (contrast > AA_CONTRAST))
        if not len(r):
            return
        # Corner (i, j) of the (h+1) x (w+1) lattice sits at pixel (j - 0.5, i - 0.5).
        corner_ids = np.stack([r * (w + 1) + c, r * (w + 1) + c + 1,
                               (r + 1) * (w + 1) + c, (r + 1) * (w + 1) + c + 1], 1)
        ids, inverse = _unique_ids(corner_ids, (h + 1) * (w + 1))
        uv = np.stack([origin[0] + ids % (w + 1) - 0.5, origin[1] + ids // (w + 1) - 0.5], 1)
        rays = _rays(K, T_world_cam, uv)
        hit = self._cast(rays)
        m = np.isfinite(hit["t_hit"])
        corner = np.full((len(ids), 3), np.nan, np.float32)
        if m.any():
            t = hit["t_hit"][m]
            corner[m] = self._color(*self._surface(rays[m], t, hit["primitive_ids"][m],
                                                   hit["primitive_uvs"][m]),
                                    t, np.full(len(t), K[0, 0]))
        samples = corner[inverse.reshape(-1, 4)]                       # (P, 4, 3)
        samples = np.where(np.isnan(samples), bg[r, c][:, None, :], samples)
        img[r, c] = 0.5 * img[r, c] + 0.125 * samples.sum(axis=1)

    def _roi(self, K: np.ndarray, T_world_cam: np.ndarray, w: int, h: int
             ) -> tuple[int, int, int, int]:
        """Pixel box (x0, y0, x1, y1), end exclusive, holding the object's projection.

        Every hit pixel lies at least 2 pixels inside it, so edge tests at its
        border see only background beyond (the results do not depend on the box).
        """
        uv, z = project(self.outline, K, T_world_cam)
        if (z <= 0).any():  # a hull point behind the camera: no useful bound
            return 0, 0, w, h
        x0 = int(np.clip(np.floor(uv[:, 0].min()) - 2, 0, w))
        y0 = int(np.clip(np.floor(uv[:, 1].min()) - 2, 0, h))
        x1 = int(np.clip(np.ceil(uv[:, 0].max()) + 3, x0 + 1, w))
        y1 = int(np.clip(np.ceil(uv[:, 1].max()) + 3, y0 + 1, h))
        return x0, y0, x1, y1

    def _surface(self, rays: np.ndarray, t: np.ndarray, prim: np.ndarray, uvs: np.ndarray
                 ) -> tuple[np.ndarray, ...]:
        """Hit points, normals facing the camera, unit view vectors (N, 3) and material ids (N,)."""
        dirs = rays[:, 3:]
        pts = rays[:, :3] + dirs * t[:, None]
        prim = prim.astype(np.int64)
        n = self._normals(prim, uvs, dirs)
        view = -dirs / np.sqrt(_dot(dirs, dirs))[:, None]
        mat = self.shape.materials(self.shape.part_ids[prim], pts, n)
        return pts, n, view, mat

    def _color(self, pts: np.ndarray, n: np.ndarray, view: np.ndarray, mat: np.ndarray,
               t: np.ndarray, focal: np.ndarray) -> np.ndarray:
        """sRGB colours (N, 3) in [0, 1] of surface points seen at z-depth t (N,).

        focal (N,): focal length in pixels at each sample's sampling rate
        (for the texture filter's footprint).
        """
        d = self.shape.diagonal
        # Footprint of a pixel on the surface, widened at grazing angles.
        cos = np.clip(np.abs(_dot(n, view)), 0.25, 1)
        fp = t / (focal * d) / cos
        # Shadow rays toward the key light, from just above the surface.
        shadow_rays = np.empty((len(pts), 6), np.float32)
        shadow_rays[:, :3] = pts + n * (2e-3 * d)
        shadow_rays[:, 3:] = self.app.key_dir
        occluded = self.scene.test_occlusions(
            self._o3d.core.Tensor(shadow_rays), nthreads=self.threads).numpy()
        lin = shade(self.app, mat, pts / d, n, view, 1.0 - occluded.astype(np.float32), fp)
        if self._env is not None:
            k = self.surroundings.reflect[mat]
            shiny = np.flatnonzero(k > 0)
            if len(shiny):
                ns, vs = n[shiny], view[shiny]
                F = fresnel(_dot(ns, vs), self._f0[mat[shiny]])
                lin[shiny] += (F * k[shiny])[:, None] * reflection(self._env, ns, vs)
        return np.clip(lin, 0, 1) ** (1 / 2.2)  # linear -> display (gamma 2.2)

    def paint_ground(self, K: np.ndarray, T_world_cam: np.ndarray, background: np.ndarray
                     ) -> np.ndarray:
        """The background (H, W, 3) sRGB float with the ground plane drawn over it.

        Pixels whose ray falls to the plane y = ground.y get the tiled albedo,
        lit by the instance's sky and key light, darkened by the contact
        shadow and by the key light's cast shadow (shadow rays against the
        object, blurred in the image for a soft edge), and faded into the
        background with distance, which stands in for the horizon. The
        ground is smooth, so it is shaded at half resolution and upsampled:
        it was the randomized generator's costliest step.
        """
        g = self.surroundings.ground
        app = self.app
        H, W = background.shape[:2]
        k = 2 if min(H, W) >= 64 else 1
        h, w = -(-H // k), -(-W // k)
        Ks = K.copy()
        Ks[:2, :2] /= k
        Ks[:2, 2] = (K[:2, 2] + 0.5) / k - 0.5   # pixel centres stay at integers
        rays = _rays(Ks, T_world_cam, _grid(w, h))
        o, dirs = rays[:, :3], rays[:, 3:]
        down = dirs[:, 1] < -1e-6
        t = np.where(down, (g.y - o[:, 1]) / np.where(down, dirs[:, 1], -1), -1)
        hit = np.flatnonzero((t > 0) & (o[:, 1] > g.y))
        if not len(hit):
            return background
        p = o[hit] + dirs[hit] * t[hit, None]
        xz = p[:, [0, 2]]
        radius = np.linalg.norm(xz, axis=1)   # from the object's centre, on the ground
        d = self.shape.diagonal
        # Cast shadow: only points near the object can be shadowed by it.
        near = np.flatnonzero(radius < 2.5 * d / max(app.key_dir[1], 0.2))
        shadow = np.zeros(h * w, np.float32)
        if len(near) and app.key_dir[1] > 0:
            start = p[near] + np.array([0, 1e-3 * d, 0], np.float32)
            srays = np.concatenate([start, np.broadcast_to(app.key_dir, start.shape)], 1)
            occ = self.scene.test_occlusions(self._o3d.core.Tensor(srays.astype(np.float32)),
                                             nthreads=self.threads).numpy()
            shadow[hit[near]] = occ.astype(np.float32)
            shadow = cv2.GaussianBlur(shadow.reshape(h, w), (0, 0),
                                      g.softness * W / 128 / k).reshape(-1)
        key = app.key_color * max(float(app.key_dir[1]), 0.0)
        light = app.sky[None] + key[None] * (1 - g.shadow * shadow[hit])[:, None]
        lin = ground_colour(g, xz) * light * contact_shadow(g, xz)[:, None]
        layer = np.zeros((h * w, 4), np.float32)   # premultiplied colour + coverage
        a = (np.exp(-(radius / g.fade) ** 2) if g.edge is None
             else (radius < g.edge).astype(np.float32))
        layer[hit, :3] = np.clip(lin, 0, 1) ** (1 / 2.2) * a[:, None]
        layer[hit, 3] = a
        if k > 1:
            layer = cv2.resize(layer.reshape(h, w, 4), (W, H), interpolation=cv2.INTER_LINEAR)
        layer = layer.reshape(H, W, 4)
        return (layer[..., :3] + (1 - layer[..., 3:]) * background).astype(np.float32)

    def _keypoint_rays(self, T_world_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rays (K, 6) from the camera toward the keypoints and their distances (K,)."""
        kp = self.shape.keypoints
        eye = T_world_cam[:3, 3]
        dirs = kp - eye
        dist = np.linalg.norm(dirs, axis=1)
        return np.concatenate([np.broadcast_to(eye, kp.shape), dirs / dist[:, None]], 1), dist

    def _keypoints(self, K: np.ndarray, T_world_cam: np.ndarray, w: int, h: int,
                   t: np.ndarray, dist: np.ndarray) -> np.ndarray:
        """(K, 3): pixel u, v and visibility (inside the image and not occluded).

        t (K,) the first hits along _keypoint_rays, dist (K,) the keypoints' distances.
        """
        uv, z = project(self.shape.keypoints, K, T_world_cam)
        unoccluded = ~(t < dist - KEYPOINT_TOLERANCE * self.shape.diagonal)
        inside = (uv[:, 0] >= -0.5) & (uv[:, 0] <= w - 0.5) & (uv[:, 1] >= -0.5) \
            & (uv[:, 1] <= h - 0.5) & (z > 0)
        return np.column_stack([uv, (inside & unoccluded).astype(np.float64)])
