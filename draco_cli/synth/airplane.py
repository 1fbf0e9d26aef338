"""Procedural airplanes: fuselage, swept tapered wings, tail and engines.

Built in a frame where the fuselage has length 1 (z from -0.5 at the tail to
+0.5 at the nose, +y up, +x the left wing since x = y cross z), then centred
and scaled to the instance's diagonal. Lifting surfaces are lofts of a
symmetric four-digit NACA thickness section; tails are conventional,
cruciform or T; engines hang under the wings (2 or 4) or sit on the rear
fuselage (2). Keypoints are defined from the parameters, so keypoint k is
the same part on every instance.
"""
from __future__ import annotations

import numpy as np

from .mesh import PartMesh, add_loft, box, fan, superellipse
from .shape import (ACCENT, BODY, GLASS, INTAKE, METAL, WING, ShapeInstance, normalise,
                    stations)

TAILS = ("conventional", "cruciform", "t_tail")
ENGINES = ("wing2", "wing4", "rear2")

P_FUSELAGE, P_WING, P_STAB, P_FIN, P_NACELLE, P_INTAKE, P_PYLON = range(1, 8)

KEYPOINT_NAMES = [
    "nose", "cockpit", "tail",
    "wing_tip_left", "wing_tip_right", "wing_root_front_left", "wing_root_front_right",
    "wing_root_back_left", "wing_root_back_right",
    "stabilizer_tip_left", "stabilizer_tip_right", "fin_top",
    "engine_left", "engine_right",
]

N_AIRFOIL = 24   # points per lifting-surface section (leading edge index 0, trailing N/2)
N_FUSE = 24      # points per fuselage cross-section (index N/4 is the top)


def sample_params(rng: np.random.Generator) -> dict:
    """Draw one airplane's shape parameters."""
    u = lambda lo, hi: float(rng.uniform(lo, hi))  # noqa: E731
    tail = TAILS[rng.integers(len(TAILS))]
    engines = str(rng.choice(ENGINES, p=[0.45, 0.3, 0.25]))
    if engines == "rear2":
        tail = "t_tail"  # rear-mounted engines need the stabiliser out of their way
    p = dict(tail=tail, engines=engines,
             radius=u(0.035, 0.07), ellipticity=u(1.0, 1.15),
             nose_length=u(0.07, 0.16), nose_power=u(0.38, 0.6),
             tail_length=u(0.22, 0.34), tail_end=u(0.12, 0.3), upsweep=u(0.5, 0.95),
             wing_span=u(0.38, 0.65), wing_chord=u(0.14, 0.26), wing_taper=u(0.2, 0.5),
             wing_sweep=u(0.0, 38.0), wing_dihedral=u(-2.0, 8.0), wing_z=u(0.02, 0.2),
             wing_height=float(rng.choice([-0.55, 0.0, 0.6])), wing_thickness=u(0.08, 0.14),
             stab_span=u(0.12, 0.22), stab_chord=u(0.08, 0.14), stab_taper=u(0.4, 0.7),
             stab_sweep=u(15.0, 40.0), stab_dihedral=u(0.0, 8.0),
             fin_height=u(0.10, 0.20), fin_chord=u(0.12, 0.2), fin_taper=u(0.3, 0.7),
             fin_sweep=u(25.0, 50.0),
             engine_radius=u(0.018, 0.034), engine_length=u(0.08, 0.15),
             engine_span=u(0.28, 0.42), cockpit=u(0.55, 0.8))
    if p["wing_height"] > 0:
        p["wing_dihedral"] = min(p["wing_dihedral"], 1.0)  # high wings droop, not rise
    return p


# ---------------------------------------------------------------- fuselage
def _fuselage(z: np.ndarray, p: dict) -> tuple[np.ndarray, np.ndarray]:
    """Radius and centre-line height of the fuselage at z (arrays like z)."""
    R = p["radius"]
    s_nose = np.clip((0.5 - z) / p["nose_length"], 0, 1)
    s_tail = np.clip((z + 0.5) / p["tail_length"], 0, 1)     # 0 at the tail end
    r_nose = np.maximum(s_nose ** p["nose_power"], 0.04)
    r_tail = p["tail_end"] + (1 - p["tail_end"]) * (1 - (1 - s_tail) ** 2)
    r = R * np.minimum(r_nose, r_tail)
    # The tail cone sweeps up: its top stays near the cabin roof line.
    yc = p["upsweep"] * (R - r) * (s_tail < 1) * p["ellipticity"]
    return r, yc


def _fuselage_rings(z: np.ndarray, p: dict) -> np.ndarray:
    r, yc = _fuselage(z, p)
    unit = superellipse(N_FUSE, 2.0)
    x = unit[None, :, 0] * r[:, None]
    y = yc[:, None] + unit[None, :, 1] * r[:, None] * p["ellipticity"]
    return np.stack([x, y, np.broadcast_to(z[:, None], x.shape)], -1)


def _inside_fuselage(pt: np.ndarray, p: dict) -> bool:
    r, yc = _fuselage(np.array([pt[2]]), p)
    return bool((pt[0] / r[0]) ** 2 + ((pt[1] - yc[0]) / (r[0] * p["ellipticity"])) ** 2 < 1.0)


# ---------------------------------------------------------------- lifting surfaces
def _airfoil(thickness: float) -> np.ndarray:
    """Closed symmetric section, (N, 2) as (chordwise 0..1 from the LE, thickness)."""
    k = N_AIRFOIL // 2
    x = 0.5 * (1 - np.cos(np.linspace(0, np.pi, k + 1)))      # cosine spacing, LE..TE
    yt = 5 * thickness * (0.2969 * np.sqrt(x) - 0.1260 * x - 0.3516 * x ** 2
                          + 0.2843 * x ** 3 - 0.1036 * x ** 4)
    yt[-1] = 0.0  # closed trailing edge
    upper = np.stack([x, yt], -1)                              # LE -> TE
    lower = np.stack([x[::-1][1:-1], -yt[::-1][1:-1]], -1)     # TE -> LE, no repeats
    return np.concatenate([upper, lower])


def _surface(root_le, span_dir, span, chord, taper, sweep_deg, thickness, normal_dir,
             n_sections: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Rings of a tapered, swept lifting surface and its leading-edge points.

    root_le (3,) leading edge at the root; span_dir (3,) unit vector along
    the span (tilted by dihedral); the chord runs along -z; normal_dir (3,)
    is the thickness direction. Returns rings (S, N, 3) and LE points (S, 3).
    """
    root_le = np.asarray(root_le, float)
    span_dir = np.asarray(span_dir, float)
    normal_dir = np.asarray(normal_dir, float)
    sec = _airfoil(thickness)
    t = np.linspace(0, 1, n_sections)
    back = np.tan(np.radians(sweep_deg)) * span
    rings, les = [], []
    for ti in t:
        c = chord * (1 - ti * (1 - taper))
        le = root_le + span_dir * span * ti + np.array([0, 0, -back * ti])
        ring = le[None, :] + sec[:, :1] * c * np.array([0, 0, -1.0]) \
            + sec[:, 1:] * c * normal_dir[None, :]
        rings.append(ring)
        les.append(le)
    return np.array(rings), np.array(les)


def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _root_exit(rings: np.ndarray, index: int, p: dict) -> np.ndarray:
    """Where the line through ring vertex ``index`` of root and tip leaves the fuselage."""
    a, b = rings[0, index], rings[-1, index]
    lo, hi = 0.0, 1.0
    if not _inside_fuselage(a, p):
        return a
    for _ in range(40):
        mid = (lo + hi) / 2
        if _inside_fuselage(a + (b - a) * mid, p):
            lo = mid
        else:
            hi = mid
    return a + (b - a) * (hi + 1e-3)


def build(p: dict, diagonal: float) -> ShapeInstance:
    """Mesh, parts and keypoints of the airplane with parameters ``p``."""
    m = PartMesh()
    z_ck = 0.5 - p["nose_length"] * (1 + p["cockpit"] * 0.6)
    zf = stations(-0.5, 0.5, 40, [z_ck, 0.5 - p["nose_length"], -0.5 + p["tail_length"]])
    fus = _fuselage_rings(zf, p)
    add_loft(m, fus, P_FUSELAGE)
    nose = fus[-1].mean(0)
    tail = fus[0].mean(0)
    cockpit = fus[np.searchsorted(zf, z_ck), N_FUSE // 4]

    kps: dict[str, np.ndarray] = {"nose": nose, "cockpit": cockpit, "tail": tail}
    R = p["radius"]
    # Wings: roots on the centre line (inside the fuselage), tips outboard.
    wy = p["wing_height"] * R * p["ellipticity"]
    dih = np.radians(p["wing_dihedral"])
    wing_rings = {}
    for side, name in ((1.0, "left"), (-1.0, "right")):
        span_dir = _unit([side * np.cos(dih), np.sin(dih), 0])
        rings, les = _surface([0, wy, p["wing_z"]], span_dir, p["wing_span"], p["wing_chord"],
                              p["wing_taper"], p["wing_sweep"], p["wing_thickness"],
                              [0, 1, 0])
        add_loft(m, rings if side > 0 else rings[:, ::-1], P_WING, cap_start=False)
        wing_rings[name] = (rings, les, span_dir)
        kps[f"wing_tip_{name}"] = les[-1]
        kps[f"wing_root_front_{name}"] = _root_exit(rings, 0, p)
        kps[f"wing_root_back_{name}"] = _root_exit(rings, N_AIRFOIL // 2, p)

    # Vertical fin on the tail cone: sections stacked along +y, thickness along x.
    z_fin = -0.5 + 0.02 + p["fin_chord"]
    r_f, yc_f = _fuselage(np.array([z_fin]), p)
    fin_root_y = yc_f[0]
    fin_h = p["fin_height"] + r_f[0] * p["ellipticity"]
    rings, les = _surface([0, fin_root_y, z_fin], [0, 1, 0], fin_h, p["fin_chord"],
                          p["fin_taper"], p["fin_sweep"], 0.10, [1, 0, 0])
    add_loft(m, rings, P_FIN, cap_start=False)
    kps["fin_top"] = les[-1]

    # Horizontal stabiliser: on the tail cone, across the fin, or on top of it.
    frac = {"conventional": 0.0, "cruciform": 0.5, "t_tail": 1.0}[p["tail"]]
    le_at = rings[0, 0] + (les[-1] - rings[0, 0]) * frac
    if frac == 0.0:
        sy, sz, chord = yc_f[0], z_fin - 0.01, p["stab_chord"]
    else:
        fin_c = p["fin_chord"] * (1 - frac * (1 - p["fin_taper"]))
        sy = fin_root_y + frac * fin_h - (0.004 if frac == 1.0 else 0.0)
        chord = min(p["stab_chord"], 1.1 * fin_c)
        sz = le_at[2] - 0.1 * fin_c
    sdih = np.radians(p["stab_dihedral"])
    for side, name in ((1.0, "left"), (-1.0, "right")):
        span_dir = _unit([side * np.cos(sdih), np.sin(sdih), 0])
        srings, sles = _surface([0, sy, sz], span_dir, p["stab_span"], chord, p["stab_taper"],
                                p["stab_sweep"], 0.09, [0, 1, 0], n_sections=2)
        add_loft(m, srings if side > 0 else srings[:, ::-1], P_STAB, cap_start=frac == 1.0)
        kps[f"stabilizer_tip_{name}"] = sles[-1]

    # Engines: nacelles are lofts with a dark intake disc at the front.
    re, le_len = p["engine_radius"], p["engine_length"]
    spots = []
    if p["engines"] == "rear2":
        ze = -0.5 + p["tail_length"] * 0.75
        r_e, yc_e = _fuselage(np.array([ze]), p)
        for side in (1.0, -1.0):
            c = np.array([side * (r_e[0] + re + 0.012), yc_e[0] + 0.25 * r_e[0], ze])
            spots.append((side, c, "side"))
    else:
        fracs = [p["engine_span"]] + ([min(p["engine_span"] + 0.3, 0.8)]
                                      if p["engines"] == "wing4" else [])
        for side, name in ((1.0, "left"), (-1.0, "right")):
            rings, les, span_dir = wing_rings[name]
            for f in fracs:
                le = les[0] + (les[-1] - les[0]) * f
                chord_here = p["wing_chord"] * (1 - f * (1 - p["wing_taper"]))
                c = np.array([le[0], le[1] - p["wing_thickness"] * chord_here * 0.5 - re - 0.012,
                              le[2] + 0.35 * le_len])
                spots.append((side, c, "under"))
    engine_kps = {}
    for side, c, mount in spots:
        ze = np.linspace(c[2] - le_len, c[2], 8)
        rad = re * (1.0 - 0.35 * np.clip((c[2] - 0.45 * le_len - ze) / (0.55 * le_len), 0, 1) ** 2)
        t = np.linspace(0, 2 * np.pi, 20, endpoint=False)
        ring_u = np.stack([np.cos(t), np.sin(t)], -1)
        rings = np.stack([np.column_stack([c[0] + ring_u[:, 0] * r, c[1] + ring_u[:, 1] * r,
                                           np.full(20, z)]) for z, r in zip(ze, rad)])
        add_loft(m, rings, P_NACELLE, cap_end=False)
        iv, it = fan(rings[-1])
        m.add(iv, it, P_INTAKE)
        if mount == "under":
            top = c[1] + re
            verts, tris = box([c[0], top + 0.008, c[2] - 0.4 * le_len], [0.004, 0.012, 0.3 * le_len])
        else:
            verts, tris = box([c[0] - side * (re + 0.006), c[1], c[2] - 0.5 * le_len],
                              [0.012, 0.004, 0.3 * le_len])
        m.add(verts, tris, P_PYLON)
        key = "engine_left" if side > 0 else "engine_right"
        if key not in engine_kps:  # the inboard engine on each side
            engine_kps[key] = np.array([c[0], c[1], c[2]])
    kps.update(engine_kps)

    kp = np.array([kps[n] for n in KEYPOINT_NAMES], float)
    verts, tris, parts = m.arrays()
    verts, kp, scale, offset = normalise(verts, kp, diagonal)

    def materials(part: np.ndarray, pts: np.ndarray, normals: np.ndarray) -> np.ndarray:
        return _materials(p, z_ck, part, pts / scale + offset, normals)

    return ShapeInstance("airplane", verts, tris, parts, kp, list(KEYPOINT_NAMES), diagonal,
                         dict(p), materials)


def _materials(p: dict, z_ck: float, part: np.ndarray, q: np.ndarray, n: np.ndarray
               ) -> np.ndarray:
    mat = np.full(len(part), BODY, np.int32)
    mat[(part == P_WING) | (part == P_STAB) | (part == P_PYLON)] = WING
    mat[part == P_FIN] = ACCENT
    mat[part == P_NACELLE] = METAL
    mat[part == P_INTAKE] = INTAKE
    fus = part == P_FUSELAGE
    r, yc = _fuselage(q[:, 2], p)
    rel_y = (q[:, 1] - yc) / np.maximum(r * p["ellipticity"], 1e-6)
    cockpit = fus & (np.abs(q[:, 2] - z_ck) < 0.35 * p["nose_length"]) & (rel_y > 0.35) \
        & (q[:, 2] > z_ck - 0.02)
    mat[cockpit] = GLASS
    return mat
