"""The global depth scale that makes one object's predicted position agree across views.

A monocular depth network that is off by a factor k everywhere moves each view's
predicted object centre along that view's rays: the pose from NOCS and depth
keeps its rotation and has its translation (and size) multiplied by k (Umeyama's
similarity is equivariant to scaling the target points). The object stands still
while the camera moves, so with known camera poses (training's weak supervision,
no depth) the k that brings every view's centre to one world point is
measurable. Pure numpy; docs/RESULTS.md, session 30, says why the models need it.
"""
from __future__ import annotations

import numpy as np

# The factors a model card may hold: a calibration, not a repair of a broken model.
SCALE_RANGE = (0.5, 2.0)


def consistent_scale(T_world_cam: np.ndarray, t_cam: np.ndarray) -> float:
    """k minimising the spread of the world centres o_v + k R_v t_v over the views.

    T_world_cam (V, 4, 4) camera-to-world poses (R_v, o_v); t_cam (V, 3) the object's
    predicted centre in each camera. Least squares in closed form:
    k = -sum (o_v - mean o) . (a_v - mean a) / sum |a_v - mean a|^2, a_v = R_v t_v.
    Raises ValueError for fewer than 2 views or cameras that do not move relative to the
    predicted offsets (a zero denominator).
    """
    T = np.asarray(T_world_cam, float)
    t = np.asarray(t_cam, float)
    if T.ndim != 3 or T.shape[1:] != (4, 4) or t.shape != (len(T), 3):
        raise ValueError(f"expected (V, 4, 4) poses and (V, 3) centres, got {T.shape}, "
                         f"{t.shape}")
    if len(T) < 2:
        raise ValueError("a scale needs 2 views or more")
    o = T[:, :3, 3] - T[:, :3, 3].mean(0)
    a = np.einsum("vij,vj->vi", T[:, :3, :3], t)
    size = float((a * a).sum())
    a -= a.mean(0)
    den = float((a * a).sum())
    if den <= 1e-12 * size or size == 0:
        raise ValueError("the views' predicted offsets do not vary: no scale is measurable")
    return -float((o * a).sum()) / den
