"""Appearance: per-instance materials, solid procedural texture and lighting.

Texture is a function of the object-space hit point (normalised by the
diagonal), so every view of an instance sees the same texture at the same
place: value-noise mottling, panel seams, stripes and decals. Shading is
Lambert + Blinn-Phong with a key light (with shadows), a fill light and a
sky/ground ambient, all fixed in the object frame for the whole instance.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .shape import (ACCENT, BODY, GLASS, HEADLIGHT, INTAKE, METAL, RIM, TAILLIGHT, TRIM, TYRE,
                    WING)

N_MATERIALS = 12
_TEXTURED = np.isin(np.arange(N_MATERIALS), [BODY, ACCENT, WING])  # by material id
_LATTICE = 32  # value-noise lattice period (cells)


@dataclass
class Appearance:
    """Everything about an instance's look; sampled once, fixed across its views."""

    albedo: np.ndarray        # (N_MATERIALS, 3) linear RGB per material id
    specular: np.ndarray      # (N_MATERIALS,) specular strength
    shininess: np.ndarray     # (N_MATERIALS,) Blinn-Phong exponent
    metallic: np.ndarray      # (N_MATERIALS,) 0..1, tints the highlight by the albedo
    emissive: np.ndarray      # (N_MATERIALS,) self-lit part of the colour
    noise_table: np.ndarray   # ((_LATTICE+1)**3,) periodic lattice values in [0, 1]
    noise_freq: float
    noise_amp: float
    tint: np.ndarray          # (3,) second colour for the two-tone blotches
    seams: np.ndarray         # (S,) seam positions along the seam axis (normalised)
    seam_axis: int
    stripe: tuple[float, float, float, np.ndarray] | None  # (axis, centre, half width, colour)
    decals: np.ndarray        # (D, 3) centres (normalised coordinates)
    decal_radii: np.ndarray   # (D,)
    decal_colors: np.ndarray  # (D, 3)
    windows: tuple[float, float, float] | None  # airplane cabin windows: (y, half h, pitch)
    key_dir: np.ndarray       # (3,) unit, toward the key light (object frame)
    key_color: np.ndarray     # (3,)
    fill_dir: np.ndarray
    fill_color: np.ndarray
    sky: np.ndarray           # (3,) ambient from above
    ground: np.ndarray        # (3,) ambient from below

    def __post_init__(self) -> None:
        # float32 throughout: NumPy would promote float32 pixels to float64
        # when combined with a float64 vector.
        for name, value in vars(self).items():
            if isinstance(value, np.ndarray) and value.dtype.kind == "f":
                setattr(self, name, value.astype(np.float32))
        if self.stripe is not None:
            axis, centre, half, color = self.stripe
            self.stripe = (axis, centre, half, np.asarray(color, np.float32))

    def summary(self) -> dict:
        """JSON-able record of the main choices (for instance.json)."""
        return {"body_rgb": _srgb_list(self.albedo[BODY]),
                "accent_rgb": _srgb_list(self.albedo[ACCENT]),
                "body_specular": round(float(self.specular[BODY]), 4),
                "body_shininess": round(float(self.shininess[BODY]), 2),
                "body_metallic": round(float(self.metallic[BODY]), 4),
                "stripe": self.stripe is not None, "decals": int(len(self.decals)),
                "key_light_dir": [round(float(v), 5) for v in self.key_dir]}


def _srgb_list(c: np.ndarray) -> list[float]:
    return [round(float(v), 4) for v in np.clip(c, 0, 1) ** (1 / 2.2)]


def _hsv(h: float, s: float, v: float) -> np.ndarray:
    """HSV (all 0..1) -> linear RGB."""
    i = int(h * 6) % 6
    f = h * 6 - int(h * 6)
    p, q, t = v * (1 - s), v * (1 - f * s), v * (1 - (1 - f) * s)
    rgb = [(v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q)][i]
    return np.array(rgb) ** 2.2


def _random_color(rng: np.random.Generator) -> np.ndarray:
    kind = rng.random()
    if kind < 0.25:      # white / silver / grey / black, as car parks are
        return np.full(3, rng.choice([0.85, 0.6, 0.35, 0.08]) ** 2.2) * rng.uniform(0.9, 1.05)
    return _hsv(rng.random(), rng.uniform(0.45, 0.95), rng.uniform(0.45, 0.95))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def sample_appearance(rng: np.random.Generator, category: str,
                      surface_points: np.ndarray, diagonal: float) -> Appearance:
    """Draw an instance's materials, texture and lights.

    surface_points (P, 3): points on the instance (scene units), where decals
    may be centred.
    """
    alb = np.zeros((N_MATERIALS, 3))
    spec = np.full(N_MATERIALS, 0.1)
    shin = np.full(N_MATERIALS, 16.0)
    metal = np.zeros(N_MATERIALS)
    emis = np.zeros(N_MATERIALS)
    body = _random_color(rng)
    accent = _random_color(rng)
    alb[BODY] = body
    alb[ACCENT] = accent if category == "airplane" else body
    alb[GLASS] = np.array([0.02, 0.025, 0.035]) * rng.uniform(0.6, 1.6)
    alb[TYRE] = np.full(3, 0.018)
    alb[RIM] = np.full(3, rng.uniform(0.25, 0.6))
    alb[HEADLIGHT] = np.array([0.9, 0.9, 0.8])
    alb[TAILLIGHT] = np.array([0.6, 0.02, 0.02])
    alb[TRIM] = np.full(3, rng.uniform(0.01, 0.04))
    alb[METAL] = np.full(3, rng.uniform(0.3, 0.6)) if rng.random() < 0.6 else body
    alb[INTAKE] = np.full(3, 0.01)
    alb[WING] = np.full(3, rng.uniform(0.4, 0.8)) if rng.random() < 0.5 else body
    spec[BODY] = spec[ACCENT] = spec[WING] = rng.uniform(0.05, 0.45)
    shin[BODY] = shin[ACCENT] = shin[WING] = rng.uniform(12, 160)     # roughness
    metal[BODY] = metal[ACCENT] = rng.uniform(0.0, 0.9)                # metallic-like
    spec[GLASS], shin[GLASS] = 0.9, 200.0
    spec[RIM], shin[RIM], metal[RIM] = 0.7, 60.0, 0.9
    spec[METAL], shin[METAL], metal[METAL] = 0.6, 50.0, 0.8
    spec[TYRE], shin[TYRE] = 0.05, 8.0
    emis[HEADLIGHT], emis[TAILLIGHT] = 0.6, 0.4

    # Texture.
    stripe = None
    if rng.random() < 0.45:
        if category == "car":  # along the length, on the centre line or offset pairs
            stripe = (0, float(rng.choice([0.0, rng.uniform(0.04, 0.1)])),
                      float(rng.uniform(0.012, 0.035)), _random_color(rng))
        else:                  # a cheatline along the fuselage side
            stripe = (1, float(rng.uniform(-0.02, 0.02)), float(rng.uniform(0.006, 0.015)),
                      _random_color(rng))
    n_dec = int(rng.integers(2, 7))
    idx = rng.choice(len(surface_points), size=n_dec, replace=False)
    decals = surface_points[idx] / diagonal
    seams = np.sort(rng.uniform(-0.45, 0.45, size=int(rng.integers(3, 8))))
    windows = None
    if category == "airplane":
        windows = (float(rng.uniform(0.005, 0.02)), float(rng.uniform(0.004, 0.008)),
                   float(rng.uniform(0.012, 0.022)))
    key = _unit(np.array([rng.uniform(-1, 1), rng.uniform(0.4, 1.2), rng.uniform(-1, 1)]))
    fill = _unit(np.array([-key[0], rng.uniform(0.0, 0.5), -key[2]]))
    warm = rng.uniform(-0.08, 0.08)
    return Appearance(
        albedo=alb, specular=spec, shininess=shin, metallic=metal, emissive=emis,
        noise_table=periodic_table(rng), noise_freq=float(rng.uniform(6, 14)),
        noise_amp=float(rng.uniform(0.15, 0.35)),
        tint=_random_color(rng), seams=seams, seam_axis=2, stripe=stripe,
        decals=decals, decal_radii=rng.uniform(0.02, 0.06, n_dec),
        decal_colors=np.array([_random_color(rng) for _ in range(n_dec)]),
        windows=windows,
        key_dir=key, key_color=np.array([1.0 + warm, 1.0, 1.0 - warm]) * rng.uniform(2.0, 3.2),
        fill_dir=fill, fill_color=np.full(3, rng.uniform(0.3, 0.7)),
        sky=np.array([0.55, 0.6, 0.7]) * rng.uniform(0.4, 0.8),
        ground=np.array([0.3, 0.27, 0.22]) * rng.uniform(0.2, 0.5))


# ---------------------------------------------------------------- texture
def value_noise(q: np.ndarray, table: np.ndarray) -> np.ndarray:
    """Smooth 3D value noise in [0, 1] at points q (N, 3) in lattice units.

    table: (_LATTICE + 1)**3 lattice values, periodic (the last layer repeats
    the first), so that a cell's far corners need no wrap-around.
    """
    f = np.floor(q)
    t = q - f
    t = t * t * (3 - 2 * t)                      # smoothstep: C1 across cells
    L1 = _LATTICE + 1
    i = f.astype(np.int64) % _LATTICE
    # Flat index of the cell's first corner; the other seven are constant offsets.
    first = (i[:, 0] * L1 + i[:, 1]) * L1 + i[:, 2]
    wx = (1 - t[:, 0], t[:, 0])
    wy = (1 - t[:, 1], t[:, 1])
    wz0, wz1 = 1 - t[:, 2], t[:, 2]
    out = np.zeros(len(q), np.float32)
    # Eight corner lookups; measured faster here than one (N, 8) gather.
    for cx in (0, 1):
        for cy in (0, 1):
            wxy = wx[cx] * wy[cy]
            corner = first + (cx * L1 + cy) * L1
            out += table[corner] * (wxy * wz0)
            out += table[corner + 1] * (wxy * wz1)
    return out


def periodic_table(rng: np.random.Generator) -> np.ndarray:
    """Random lattice for value_noise: (_LATTICE + 1)**3 values, periodic."""
    core = rng.random((_LATTICE,) * 3)
    return np.pad(core, ((0, 1),) * 3, mode="wrap").reshape(-1)


def _nearest_distance(x: np.ndarray, sorted_values: np.ndarray) -> np.ndarray:
    """|x - nearest of sorted_values| for x (N,), by binary search."""
    j = np.clip(np.searchsorted(sorted_values, x), 1, len(sorted_values) - 1)
    lo, hi = sorted_values[j - 1], sorted_values[j]
    return np.minimum(np.abs(x - lo), np.abs(hi - x))


def band(dist: np.ndarray, half: float, footprint: np.ndarray) -> np.ndarray:
    """Coverage in [0, 1] of the band |x| < half by a pixel of width footprint at x = dist.

    A box filter in closed form: this anti-aliases thin lines and sharp
    edges of the procedural texture without extra rays.
    """
    lo = np.maximum(-half, dist - footprint / 2)
    hi = np.minimum(half, dist + footprint / 2)
    return np.clip(hi - lo, 0, None) / footprint


def body_texture(app: Appearance, q: np.ndarray, base: np.ndarray, fp: np.ndarray
                 ) -> np.ndarray:
    """Textured albedo (N, 3).

    q (N, 3) normalised object points, base (N, 3) base colours, fp (N,) the
    pixel's footprint on the surface in the same units (for filtering).
    Written as few whole-array operations as possible: this runs on every
    body pixel of every view.
    """
    f1 = app.noise_freq
    n = len(q)
    n1 = value_noise(q * f1, app.noise_table)
    n2 = value_noise(q * (f1 * 3.1) + 17.0, app.noise_table)
    fade = np.clip(2.0 - 4.0 * f1 * 3.1 * fp, 0, 1)   # drop the fine octave below 2 px
    blend = np.clip((n1 - 0.45) * 1.05, 0, 0.35)       # two-tone blotches
    col = base + (app.tint[None, :] - base) * blend[:, None]
    # Scalar darkening: fine grain, panel seams, airplane cabin windows.
    dseam = _nearest_distance(q[:, app.seam_axis], app.seams)
    gain = (1 - app.noise_amp * fade * (n2 - 0.5) * 2) * (1 - 0.7 * band(dseam, 0.0025, fp))
    if app.windows is not None:
        y0, half, pitch = app.windows
        zz = np.mod(q[:, 2], pitch) - 0.25 * pitch
        gain *= 1 - 0.97 * band(q[:, 1] - y0, half, fp) * band(zz, 0.22 * pitch, fp) \
            * (np.abs(q[:, 2]) < 0.3)
    if app.stripe is not None:
        axis, centre, half, color = app.stripe
        d = np.abs(np.abs(q[:, axis]) - centre) if centre else np.abs(q[:, axis])
        on = np.flatnonzero(d < half + fp)
        a = band(d[on], half, fp[on])[:, None]
        col[on] += (color[None, :] - col[on]) * a
    # Decals: a coloured disc with a dark rim, around a point on the surface.
    if len(app.decals):
        qq = q * q   # row sums left to right: np.sum(axis=1)'s bits for three columns, faster
        d2 = ((qq[:, 0] + qq[:, 1] + qq[:, 2])[:, None] - 2 * q @ app.decals.T
              + np.sum(app.decals ** 2, axis=1)[None, :])
        k = np.argmin(d2 - app.decal_radii[None, :] ** 2, axis=1)
        dist = np.sqrt(np.maximum(d2[np.arange(n), k], 0))
        on = np.flatnonzero(dist < app.decal_radii[k] + fp)
        if len(on):
            r, f, dd = app.decal_radii[k[on]], fp[on], dist[on]
            disc = band(dd, 0.6 * r, f)
            rim = np.clip(band(dd, r, f) - disc, 0, 1)
            col[on] = col[on] * (1 - disc - rim)[:, None] \
                + app.decal_colors[k[on]] * disc[:, None] + 0.02 * rim[:, None]
    return col * gain[:, None]


# ---------------------------------------------------------------- shading
def shade(app: Appearance, mat: np.ndarray, q: np.ndarray, normal: np.ndarray,
          view: np.ndarray, key_visible: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """Linear RGB (N, 3) of hit points.

    mat (N,) material ids; q (N, 3) normalised object points; normal (N, 3)
    unit normals facing the camera; view (N, 3) unit vectors toward the
    camera; key_visible (N,) 1 where the key light is not shadowed; fp (N,)
    pixel footprints on the surface (normalised units).
    """
    base = app.albedo[mat]
    # Index arrays rather than boolean masks: each is used four times.
    textured = np.flatnonzero(_TEXTURED[mat])
    if len(textured):
        base[textured] = body_texture(app, q[textured], base[textured], fp[textured])
    # Small-scale grain on the other light parts (rims, metal, lights) too;
    # on near-black ones (tyres, glass, trim) it would not show.
    other = np.flatnonzero((~_TEXTURED & (app.albedo.max(axis=1) > 0.05))[mat])
    if len(other):
        g = value_noise(q[other] * 40.0 + 5.0, app.noise_table)
        fade = np.clip(2.0 - 160.0 * fp[other], 0, 1)
        base[other] *= (1.0 + 0.4 * fade * (g - 0.5))[:, None]
    # Scalar light terms per point, then one small matrix product per sum:
    # sky/ground ambient, key (shadowed) and fill diffuse, metallic highlight
    # (tinted by the albedo), emission.
    ndk = normal @ app.key_dir
    ndl = np.clip(ndk, 0, None) * key_visible
    ndf = np.clip(normal @ app.fill_dir, 0, None)
    ndv = np.clip(np.einsum("ij,ij->i", normal, view), 0, 1)
    nh = np.clip((ndv + ndk) / np.sqrt(np.maximum(2 + 2 * (view @ app.key_dir), 1e-6)), 0, 1)
    spec = app.specular[mat] * nh ** app.shininess[mat] * np.clip(ndl, 0, 1)
    metal = app.metallic[mat]
    terms = np.stack([np.ones_like(ndl), normal[:, 1], ndl, ndf, 2 * spec * metal,
                      app.emissive[mat]], 1)
    M = np.stack([0.5 * (app.sky + app.ground), 0.5 * (app.sky - app.ground), app.key_color,
                  app.fill_color, app.key_color, np.ones(3, np.float32)])
    white = np.stack([spec * (1 - metal), app.specular[mat] * (1 - ndv) ** 5], 1)
    W = np.stack([app.key_color, 0.8 * app.sky])
    return base * (terms @ M) + white @ W
