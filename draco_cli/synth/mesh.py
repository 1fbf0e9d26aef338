"""Triangle-mesh building blocks for the procedural categories.

A `PartMesh` accumulates parts; every triangle carries the id of the part it
belongs to, so that the shader can give parts their own materials. Smooth
parts (lofts) share vertices and get interpolated normals; flat parts (boxes,
caps) get their own vertices so their edges stay sharp.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class PartMesh:
    vertices: list[np.ndarray] = field(default_factory=list)
    triangles: list[np.ndarray] = field(default_factory=list)
    part_ids: list[np.ndarray] = field(default_factory=list)
    _count: int = 0

    def add(self, verts: np.ndarray, tris: np.ndarray, part: int) -> None:
        """Append (N, 3) vertices and (M, 3) triangles indexing them, as ``part``."""
        verts = np.asarray(verts, dtype=np.float64).reshape(-1, 3)
        tris = np.asarray(tris, dtype=np.int64).reshape(-1, 3)
        self.vertices.append(verts)
        self.triangles.append(tris + self._count)
        self.part_ids.append(np.full(len(tris), part, dtype=np.int32))
        self._count += len(verts)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(V, 3) float64 vertices, (T, 3) int64 triangles, (T,) int32 part ids."""
        return (np.concatenate(self.vertices), np.concatenate(self.triangles),
                np.concatenate(self.part_ids))


def vertex_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals, (V, 3) unit vectors (zero where undefined)."""
    a, b, c = (vertices[triangles[:, i]] for i in range(3))
    fn = np.cross(b - a, c - a)  # length = 2 * area, so the sum is area-weighted
    vn = np.zeros_like(vertices)
    for i in range(3):
        np.add.at(vn, triangles[:, i], fn)
    norm = np.linalg.norm(vn, axis=1, keepdims=True)
    return np.divide(vn, norm, out=np.zeros_like(vn), where=norm > 1e-12)


# ---------------------------------------------------------------- primitives
def loft(rings: np.ndarray, cap_start: bool = True, cap_end: bool = True
         ) -> tuple[np.ndarray, np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
    """Skin a sequence of closed rings into a tube.

    rings: (S, N, 3), S >= 2 stations of N points each, all in the same
    angular order. Returns the tube's vertices (S*N, 3) and triangles, and a
    list of flat caps as separate (vertices, triangles) pairs.
    """
    s, n, _ = rings.shape
    i = np.arange(s - 1)[:, None]
    j = np.arange(n)[None, :]
    a = i * n + j
    b = i * n + (j + 1) % n
    c = (i + 1) * n + (j + 1) % n
    d = (i + 1) * n + j
    tris = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3),
                           np.stack([a, c, d], -1).reshape(-1, 3)])
    caps = []
    for ring, flip, want in ((rings[0], True, cap_start), (rings[-1], False, cap_end)):
        if want:
            caps.append(fan(ring, flip))
    return rings.reshape(-1, 3), tris, caps


def fan(ring: np.ndarray, flip: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """A flat cap: (N, 3) ring -> vertices (N+1, 3) with the centroid first, triangles."""
    n = len(ring)
    verts = np.concatenate([ring.mean(axis=0, keepdims=True), ring])
    j = np.arange(n)
    tris = np.stack([np.zeros(n, int), 1 + j, 1 + (j + 1) % n], -1)
    return verts, (tris[:, ::-1] if flip else tris)


def add_loft(mesh: PartMesh, rings: np.ndarray, part: int, cap_part: int | None = None,
             cap_start: bool = True, cap_end: bool = True) -> None:
    verts, tris, caps = loft(rings, cap_start, cap_end)
    mesh.add(verts, tris, part)
    for cv, ct in caps:
        mesh.add(cv, ct, part if cap_part is None else cap_part)


def box(center, half) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned box with 4 unshared vertices per face: (24, 3), (12, 3)."""
    center = np.asarray(center, float)
    half = np.asarray(half, float)
    verts, tris = [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, v = [k for k in range(3) if k != axis]
            quad = []
            for du, dv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = np.zeros(3)
                p[axis] = sign
                p[u], p[v] = du, dv
                quad.append(center + p * half)
            base = len(verts)
            verts.extend(quad)
            tris.extend([[base, base + 1, base + 2], [base, base + 2, base + 3]])
    return np.array(verts), np.array(tris)


def superellipse(n_points: int, exponent: float) -> np.ndarray:
    """Unit superellipse |x|^e + |y|^e = 1 sampled at n_points angles: (N, 2).

    Angle 0 is (1, 0); angles run counter-clockwise, so index N/8 is the
    upper-right "corner" when N is a multiple of 8.
    """
    t = np.linspace(0.0, 2.0 * np.pi, n_points, endpoint=False)
    c, s = np.cos(t), np.sin(t)
    p = 2.0 / exponent
    return np.stack([np.sign(c) * np.abs(c) ** p, np.sign(s) * np.abs(s) ** p], -1)


def cylinder_x(center, radius: float, half_width: float, n: int = 24
               ) -> tuple[np.ndarray, np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
    """Cylinder along the x axis: side (smooth) and the two caps (flat)."""
    center = np.asarray(center, float)
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    ring = np.stack([np.zeros(n), radius * np.sin(t), radius * np.cos(t)], -1)
    rings = np.stack([center + ring + [-half_width, 0, 0], center + ring + [half_width, 0, 0]])
    return loft(rings)


def ellipsoid(center, radii, n_lat: int = 8, n_lon: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """Closed ellipsoid mesh (rings of latitude between two pole vertices)."""
    center = np.asarray(center, float)
    radii = np.asarray(radii, float)
    lat = np.linspace(0, np.pi, n_lat + 1)[1:-1]
    lon = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    pts = np.stack([np.sin(la) * np.cos(lo), np.cos(la), np.sin(la) * np.sin(lo)], -1)
    verts = [center + [0, radii[1], 0]] + list((center + pts * radii).reshape(-1, 3)) \
        + [center - [0, radii[1], 0]]
    verts = np.array(verts)
    tris = []
    m = n_lon
    for j in range(m):  # top fan
        tris.append([0, 1 + (j + 1) % m, 1 + j])
    for i in range(n_lat - 2):
        for j in range(m):
            a = 1 + i * m + j
            b = 1 + i * m + (j + 1) % m
            c = 1 + (i + 1) * m + (j + 1) % m
            d = 1 + (i + 1) * m + j
            tris += [[a, b, c], [a, c, d]]
    last = len(verts) - 1
    base = 1 + (n_lat - 2) * m
    for j in range(m):
        tris.append([last, base + j, base + (j + 1) % m])
    return verts, np.array(tris)
