"""What a procedural category produces: one instance's mesh, parts and keypoints."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

# Material ids the shader knows (synth/shading.py gives each its look).
BODY, GLASS, TYRE, RIM, HEADLIGHT, TAILLIGHT, TRIM, METAL, INTAKE, ACCENT, WING = range(1, 12)


@dataclass
class ShapeInstance:
    """One procedural object, in its canonical frame (+y up, +z front).

    vertices (V, 3), triangles (T, 3), part_ids (T,) describe the mesh in
    scene units with the tight bounding box centred at the origin;
    ``diagonal`` is that box's diagonal d, so NOCS = X / d + 0.5.
    keypoints (K, 3) lie on the surface, in the same frame.
    ``materials(part_ids, points, normals)`` maps hit points (N, 3) in this
    frame with their outward normals to material ids (N,).
    """

    category: str
    vertices: np.ndarray
    triangles: np.ndarray
    part_ids: np.ndarray
    keypoints: np.ndarray
    keypoint_names: list[str]
    diagonal: float
    params: dict[str, Any]
    materials: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def normalise(vertices: np.ndarray, keypoints: np.ndarray, diagonal: float
              ) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """Centre the tight bounding box at the origin and scale its diagonal to ``diagonal``.

    Returns the new vertices, keypoints, the scale and the build-frame offset
    (the old box centre).
    """
    lo, hi = vertices.min(0), vertices.max(0)
    centre = (lo + hi) / 2
    scale = diagonal / np.linalg.norm(hi - lo)
    return (vertices - centre) * scale, (keypoints - centre) * scale, scale, centre


def lerp_profile(z: np.ndarray, knots_z, knots_v) -> np.ndarray:
    """Piecewise-linear profile through (knots_z, knots_v), knots_z increasing."""
    return np.interp(z, np.asarray(knots_z, float), np.asarray(knots_v, float))


def stations(z0: float, z1: float, n: int, extra=()) -> np.ndarray:
    """n evenly spaced stations on [z0, z1] plus the profile's kinks, sorted, unique."""
    z = np.concatenate([np.linspace(z0, z1, n), [e for e in extra if z0 <= e <= z1]])
    z = np.unique(np.round(z, 9))
    return z
