"""Procedural cars: five body styles with continuous shape parameters.

Built in a frame of length 1 (z from -0.5 at the rear to +0.5 at the nose,
y = 0 on the ground, +x the car's left side since x = y cross z), then
centred and scaled to the instance's diagonal by `shape.normalise`.

The body is a loft of rounded cross-sections whose top follows a side
profile (nose, hood, beltline, trunk deck, tail); the greenhouse is a second
loft (windshield, roof, rear window) with tumblehome; wheels, bumpers,
lights and mirrors are separate parts. Keypoints are defined from the same
parameters, so keypoint k is the same part on every instance.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from .mesh import PartMesh, add_loft, box, cylinder_x, superellipse
from .shape import (BODY, GLASS, HEADLIGHT, RIM, TAILLIGHT, TRIM, TYRE, ShapeInstance,
                    lerp_profile, normalise, stations)

STYLES = ("sedan", "hatchback", "suv", "pickup", "sports")

# Part ids (per triangle); the shader maps parts + position to materials.
P_BODY, P_CABIN, P_TYRE, P_RIM, P_BUMPER, P_HEADLIGHT, P_TAILLIGHT, P_MIRROR = range(1, 9)

KEYPOINT_NAMES = [
    "wheel_front_left", "wheel_front_right", "wheel_rear_left", "wheel_rear_right",
    "bumper_front_left", "bumper_front_right", "bumper_rear_left", "bumper_rear_right",
    "roof_front_left", "roof_front_right", "roof_rear_left", "roof_rear_right",
    "headlight_left", "headlight_right", "taillight_left", "taillight_right",
    "mirror_left", "mirror_right",
]

# Ranges per style (fractions of the length). Each entry: (low, high).
_STYLE_RANGES = {
    "sedan": dict(width=(0.40, 0.45), roof=(0.29, 0.33), clearance=(0.030, 0.045),
                  belt=(0.17, 0.20), nose=(0.13, 0.16), tail=(0.16, 0.19), trunk=(0.17, 0.20),
                  wind_base=(0.10, 0.18), wind_run=(0.12, 0.17), roof_len=(0.22, 0.32),
                  rear_run=(0.10, 0.15), wheel=(0.065, 0.080)),
    "hatchback": dict(width=(0.42, 0.47), roof=(0.33, 0.38), clearance=(0.035, 0.050),
                      belt=(0.18, 0.21), nose=(0.14, 0.17), tail=(0.18, 0.21), trunk=None,
                      wind_base=(0.16, 0.24), wind_run=(0.13, 0.18), roof_len=(0.34, 0.44),
                      rear_run=(0.03, 0.08), wheel=(0.065, 0.080)),
    "suv": dict(width=(0.40, 0.46), roof=(0.40, 0.47), clearance=(0.050, 0.070),
                belt=(0.24, 0.28), nose=(0.19, 0.23), tail=(0.23, 0.27), trunk=None,
                wind_base=(0.17, 0.24), wind_run=(0.09, 0.14), roof_len=(0.46, 0.56),
                rear_run=(0.02, 0.05), wheel=(0.085, 0.100)),
    "pickup": dict(width=(0.36, 0.41), roof=(0.36, 0.42), clearance=(0.050, 0.070),
                   belt=(0.22, 0.26), nose=(0.18, 0.22), tail=(0.22, 0.26), trunk=None,
                   wind_base=(0.18, 0.25), wind_run=(0.08, 0.12), roof_len=(0.14, 0.20),
                   rear_run=(0.02, 0.04), wheel=(0.080, 0.095)),
    "sports": dict(width=(0.44, 0.50), roof=(0.23, 0.27), clearance=(0.020, 0.030),
                   belt=(0.13, 0.16), nose=(0.08, 0.11), tail=(0.13, 0.16), trunk=(0.13, 0.16),
                   wind_base=(0.02, 0.10), wind_run=(0.14, 0.19), roof_len=(0.10, 0.16),
                   rear_run=(0.22, 0.32), wheel=(0.068, 0.082)),
}

N_RING = 32  # points per body cross-section; a multiple of 8 so index 4 is a "corner"


def sample_params(rng: np.random.Generator, style: str | None = None) -> dict:
    """Draw one car's shape parameters (a flat dict of floats plus the style)."""
    style = style or STYLES[rng.integers(len(STYLES))]
    r = _STYLE_RANGES[style]
    u = lambda key: float(rng.uniform(*r[key]))  # noqa: E731
    p = dict(style=style, width=u("width"), roof=u("roof"), clearance=u("clearance"),
             belt=u("belt"), nose=u("nose"), tail=u("tail"), wheel_radius=u("wheel"))
    p["trunk"] = u("trunk") if r["trunk"] else p["belt"]
    p["tail"] = min(p["tail"], p["trunk"])
    p["wind_base"] = u("wind_base")              # z of the windshield's base
    p["roof_front"] = p["wind_base"] - u("wind_run")
    p["roof_rear"] = p["roof_front"] - u("roof_len")
    p["cabin_rear"] = max(p["roof_rear"] - u("rear_run"), -0.47)
    p["tumblehome"] = float(rng.uniform(0.76, 0.88))
    p["body_exponent"] = float(rng.uniform(3.0, 5.0))
    p["cabin_exponent"] = float(rng.uniform(3.5, 6.0))
    p["end_taper"] = float(rng.uniform(0.05, 0.14))
    p["front_overhang"] = float(rng.uniform(0.15, 0.22))
    p["rear_overhang"] = float(rng.uniform(0.14, 0.22))
    p["tyre_width"] = float(rng.uniform(0.045, 0.065))
    p["track_inset"] = float(rng.uniform(-0.004, 0.006))
    p["rim_ratio"] = float(rng.uniform(0.55, 0.72))
    p["bumper_height"] = float(rng.uniform(0.035, 0.055))
    p["bumper_depth"] = float(rng.uniform(0.012, 0.025))
    p["light_width"] = float(rng.uniform(0.035, 0.06))
    p["light_x"] = float(rng.uniform(0.62, 0.76))   # fraction of the half width
    # Keep room between the bumper and the top of the nose / tail for the lights.
    room = p["bumper_height"] + 0.03 + 0.028
    p["nose"] = max(p["nose"], p["clearance"] + room)
    p["tail"] = max(p["tail"], p["clearance"] + room)
    p["belt"] = max(p["belt"], p["nose"] + 0.01)
    return p


# The proportions stage: how far forward the greenhouse may move, as a fraction of the
# length. The generator's sedans and sports cars have a hood of 0.32-0.48 and a trunk deck
# of 0.03-0.24, a front/back cue that real sedans do not give (hood and trunk are often
# within a few hundredths of each other); moved by up to this, the two ranges overlap.
GREENHOUSE_SHIFT = (0.0, 0.12)
# The styles with a trunk deck behind the greenhouse (the others' cabin ends at the tail).
TRUNK_STYLES = tuple(s for s, r in _STYLE_RANGES.items() if r["trunk"])


def vary_proportions(rng: np.random.Generator, p: dict,
                     shift: tuple[float, float] = GREENHOUSE_SHIFT) -> dict:
    """p with the greenhouse of a car with a trunk (TRUNK_STYLES: sedan, sports) moved
    forward by a draw from ``shift``: shorter hood, longer trunk deck, the body otherwise
    unchanged. Other styles (hatchback, SUV, pickup) are returned as they are."""
    if p["style"] not in TRUNK_STYLES:
        return dict(p)
    q = dict(p)
    d = float(rng.uniform(*shift))
    for k in ("wind_base", "roof_front", "roof_rear"):
        q[k] = p[k] + d
    # The rear window's foot keeps behind the roof's end (by at least 0.05 of the length).
    q["cabin_rear"] = min(p["cabin_rear"] + d, q["roof_rear"] - 0.05)
    return q


def _half_width(z: np.ndarray, p: dict) -> np.ndarray:
    """Plan-view half width: flat sides that round off toward the ends."""
    return 0.5 * p["width"] * (1.0 - p["end_taper"] * np.abs(2.0 * z) ** 6)


def _body_profile(z: np.ndarray, p: dict) -> tuple[np.ndarray, np.ndarray]:
    """(bottom, top) heights of the lower body along z."""
    zc1, zc0 = p["cabin_rear"], p["wind_base"]
    top = lerp_profile(z, [-0.5, -0.46, zc1, zc0, 0.46, 0.5],
                       [p["tail"], p["trunk"], p["belt"], p["belt"],
                        p["nose"] + 0.3 * (p["belt"] - p["nose"]), p["nose"]])
    bottom = p["clearance"] + 0.03 * np.abs(2.0 * z) ** 4
    return bottom, top


def _cabin_profile(z: np.ndarray, p: dict) -> tuple[np.ndarray, np.ndarray]:
    """(bottom, top) heights of the greenhouse along z (zero height at its ends)."""
    b = p["belt"] - 0.012
    top = lerp_profile(z, [p["cabin_rear"], p["roof_rear"], p["roof_front"], p["wind_base"]],
                       [p["belt"] + 0.004, p["roof"], p["roof"], p["belt"] + 0.004])
    return np.full_like(z, b), top


def _body_rings(z: np.ndarray, p: dict) -> np.ndarray:
    se = superellipse(N_RING, p["body_exponent"])
    bottom, top = _body_profile(z, p)
    a = _half_width(z, p)
    yc, b = (bottom + top) / 2, (top - bottom) / 2
    x = se[None, :, 0] * a[:, None]
    y = yc[:, None] + se[None, :, 1] * b[:, None]
    return np.stack([x, y, np.broadcast_to(z[:, None], x.shape)], -1)


def _cabin_point(z: np.ndarray, unit: np.ndarray, p: dict) -> np.ndarray:
    """Greenhouse surface points for stations z (S,) and unit section points (N, 2)."""
    bottom, top = _cabin_profile(z, p)
    yc, b = (bottom + top) / 2, (top - bottom) / 2
    a_bot = 0.97 * _half_width(z, p)
    t = (unit[None, :, 1] + 1.0) / 2.0                      # 0 at the bottom, 1 at the top
    a = a_bot[:, None] * (1.0 - t * (1.0 - p["tumblehome"]))
    x = unit[None, :, 0] * a
    y = yc[:, None] + unit[None, :, 1] * b[:, None]
    return np.stack([x, y, np.broadcast_to(z[:, None], x.shape)], -1)


def build(p: dict, diagonal: float) -> ShapeInstance:
    """Mesh, parts and keypoints of the car with parameters ``p``."""
    m = PartMesh()
    # Lower body.
    zb = stations(-0.5, 0.5, 34, [p["cabin_rear"], p["wind_base"], -0.46, 0.46])
    body = _body_rings(zb, p)
    add_loft(m, body, P_BODY)
    # Greenhouse.
    zc = stations(p["cabin_rear"], p["wind_base"], 16,
                  [p["roof_rear"], p["roof_front"]])
    unit = superellipse(N_RING, p["cabin_exponent"])
    cabin = _cabin_point(zc, unit, p)
    add_loft(m, cabin, P_CABIN)
    corner = unit[[N_RING // 8]]                                # upper "+x" corner
    corner_r = unit[[3 * N_RING // 8]]                          # upper "-x" corner
    roof_z = np.array([p["roof_front"], p["roof_rear"]])
    rl, rr = _cabin_point(roof_z, corner, p)[:, 0], _cabin_point(roof_z, corner_r, p)[:, 0]

    # Wheels: tyre + rim disc whose outer face centre is the wheel keypoint.
    rw, tw = p["wheel_radius"], p["tyre_width"]
    wheel_kps = []
    for z in (0.5 - p["front_overhang"], -0.5 + p["rear_overhang"]):
        outer = float(_half_width(np.array([z]), p)[0]) + 0.004 - p["track_inset"]
        for side in (1.0, -1.0):
            cx = side * (outer - tw / 2)
            verts, tris, caps = cylinder_x([cx, rw, z], rw, tw / 2)
            m.add(verts, tris, P_TYRE)
            for cv, ct in caps:
                m.add(cv, ct, P_TYRE)
            rv, rt, rcaps = cylinder_x([side * (outer + 0.002), rw, z], rw * p["rim_ratio"], 0.004)
            m.add(rv, rt, P_RIM)
            for cv, ct in rcaps:
                m.add(cv, ct, P_RIM)
            wheel_kps.append([side * (outer + 0.006), rw, z])

    # Bumpers at both ends, a little wider than the body there.
    a_end = float(_half_width(np.array([0.5]), p)[0])
    bh, bd = p["bumper_height"], p["bumper_depth"]
    y0 = p["clearance"] + 0.03 - 0.004
    bumper_kps = []
    for end in (1.0, -1.0):
        zc_b = end * (0.5 - 0.02 + bd / 2)
        half = np.array([a_end * 1.02, bh / 2, (0.02 + bd) / 2])
        verts, tris = box([0.0, y0 + bh / 2, zc_b], half)
        m.add(verts, tris, P_BUMPER)
        for side in (1.0, -1.0):
            bumper_kps.append([side * half[0], y0 + bh, zc_b + end * half[2]])

    # Lights on the flat end caps, between the bumper and the top of the end.
    light_kps = []
    for end, top, part in ((1.0, p["nose"], P_HEADLIGHT), (-1.0, p["tail"], P_TAILLIGHT)):
        y_l = (y0 + bh + top) / 2
        h_l = min(0.018, (top - y0 - bh) * 0.35)
        for side in (1.0, -1.0):
            c = [side * p["light_x"] * a_end, y_l, end * 0.503]
            verts, tris = box(c, [p["light_width"] / 2, h_l, 0.006])
            m.add(verts, tris, part)
            light_kps.append([c[0], y_l, end * 0.509])

    # Mirrors on the door tops just behind the windshield base; the inner
    # face sinks into the rounded body edge so that they touch it.
    zm = p["wind_base"] - 0.035
    a_m = float(_half_width(np.array([zm]), p)[0])
    half = np.array([0.03, 0.014, 0.012])
    mirror_kps = []
    for side in (1.0, -1.0):
        c = [side * (0.9 * a_m + half[0]), p["belt"] - 0.004, zm]
        verts, tris = box(c, half)
        m.add(verts, tris, P_MIRROR)
        mirror_kps.append([c[0] + side * half[0], c[1], zm])

    kps = np.array(wheel_kps + bumper_kps
                   + [rl[0], rr[0], rl[1], rr[1]] + light_kps + mirror_kps, float)
    verts, tris, parts = m.arrays()
    verts, kps, scale, offset = normalise(verts, kps, diagonal)

    def materials(part: np.ndarray, pts: np.ndarray, normals: np.ndarray) -> np.ndarray:
        return _materials(p, part, lambda rows: pts[rows] / scale + offset, normals)

    return ShapeInstance("car", verts, tris, parts, kps, list(KEYPOINT_NAMES), diagonal,
                         dict(p), materials)


def _materials(p: dict, part: np.ndarray, build_points: Callable[[np.ndarray], np.ndarray],
               n: np.ndarray) -> np.ndarray:
    """Material per hit: part ids (N,), build_points(rows) the build-frame points (R, 3) of
    the hits at rows (R,), normals (N, 3).

    Only body and cabin hits depend on position and normal, so only theirs are
    looked at (the same per-hit tests as on all hits, on fewer of them).
    """
    table = np.full(P_MIRROR + 1, BODY, np.int32)   # by part id
    table[[P_TYRE, P_RIM, P_HEADLIGHT, P_TAILLIGHT]] = TYRE, RIM, HEADLIGHT, TAILLIGHT
    if p.get("bumper_trim", True):
        table[P_BUMPER] = TRIM
    mat = table[part]

    body = np.flatnonzero(part == P_BODY)
    q, nb = build_points(body), n[body]
    # Dark wheel wells around the wheels, which reads as wheel arches.
    rw = p["wheel_radius"]
    for zw in (0.5 - p["front_overhang"], -0.5 + p["rear_overhang"]):
        well = (q[:, 1] - rw) ** 2 + (q[:, 2] - zw) ** 2 < (1.18 * rw) ** 2
        mat[body[well & (np.abs(nb[:, 0]) > 0.3)]] = TRIM
    if p["style"] == "pickup":
        bed = (q[:, 2] < p["cabin_rear"] - 0.01) & (q[:, 2] > -0.48) & (nb[:, 1] > 0.6)
        mat[body[bed & (np.abs(q[:, 0]) < 0.5 * p["width"] - 0.02)]] = TRIM

    cab = np.flatnonzero(part == P_CABIN)
    q, n = build_points(cab), n[cab]
    y = q[:, 1]
    roof = (y > p["roof"] - 0.012) | (n[:, 1] > 0.9)
    belt = y < p["belt"] + 0.012
    # Width of the greenhouse at this height, for the A / C pillars.
    t = np.clip((y - p["belt"]) / max(p["roof"] - p["belt"], 1e-6), 0, 1)
    a = 0.97 * 0.5 * p["width"] * (1 - t * (1 - p["tumblehome"]))
    pillar_ac = (np.abs(n[:, 2]) > 0.35) & (np.abs(q[:, 0]) > 0.84 * a)
    zb_pillar = 0.5 * (p["roof_front"] + p["roof_rear"])
    pillar_b = (np.abs(n[:, 0]) > 0.5) & (np.abs(q[:, 2] - zb_pillar) < 0.014)
    glass = ~roof & ~belt & ~pillar_ac & ~pillar_b
    mat[cab[glass]] = GLASS
    return mat
