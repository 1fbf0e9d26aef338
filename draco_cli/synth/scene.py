"""Scene and light randomization: a ground plane with contact and cast shadows,
reflections of the surroundings, and light presets (sun, overcast, studio).

Real cars stand on something: a floor, a road, grass, and it darkens under
them; their paint and glass mirror the surroundings, with the horizon as a
line along the flanks. The first generator had neither: objects floated over
a photo. A Scene is drawn once per instance (world-fixed, so the ground
stays put while the camera moves) and holds:

- the scene type, which also picks the backgrounds (synth/backgrounds.py);
- the ground: the plane y = y0 under the object, a texture tile mapped over
  x-z, a soft contact shadow (ambient occlusion falling off with the
  distance to the object's footprint) and the key light's cast shadow found
  by shadow rays against the object (renderer.Renderer.ground);
- the environment: each view's background (with its ground) blurred into a
  small map that paint, glass and chrome reflect with a Fresnel weight.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from .shading import Appearance
from .shape import ACCENT, BODY, GLASS, METAL, RIM, WING

# Scene types per category with their probabilities: what the object stands in.
SCENE_TYPES = {
    "car": (("studio", 0.25), ("street", 0.30), ("photo", 0.30), ("abstract", 0.15)),
    "airplane": (("sky", 0.50), ("airport", 0.20), ("photo", 0.15), ("abstract", 0.15)),
}
# Probability of a ground plane per category and scene type (cars: most
# views; airplanes: on the apron only).
GROUND_P = {"car": {"studio": 0.95, "street": 0.95, "photo": 0.75, "abstract": 0.6},
            "airplane": {"airport": 0.8}}
LIGHT_PRESETS = ("sun", "overcast", "studio", "plain")


@dataclass
class Ground:
    """The plane under the object and how it looks (scene units, world frame)."""

    y: float                 # plane height (world y; the object's lowest point or below)
    tile: np.ndarray         # (h, w, 3) float32 linear albedo, tiled over x-z
    tile_size: float         # scene units covered by one tile
    fade: float              # distance (scene units) over which it fades into the background
    footprint: np.ndarray    # (4,) x0, x1, z0, z1 of the object's footprint on the plane
    ao: float                # contact-shadow strength 0..1
    ao_radius: float         # its fall-off distance (scene units)
    shadow: float            # cast-shadow strength 0..1
    softness: float          # cast-shadow blur, pixels at 128 px
    # A floor that ends in a sharp circle of this radius around the object (a turntable's
    # far edge), instead of fading; no render stage draws one (benchmarks/flip_cues.py).
    edge: float | None = None

    @property
    def lit_colour(self) -> np.ndarray:
        """(3,) linear colour of the floor roughly as lit: what reflections and a matching
        studio backdrop show of it."""
        return self.tile.reshape(-1, 3).mean(0) * 1.5


@dataclass
class Scene:
    kind: str                       # a SCENE_TYPES name
    light: str                      # a LIGHT_PRESETS name
    ground: Ground | None
    reflect: np.ndarray             # (N_MATERIALS,) reflection weight per material id
    env_blur: float                 # how rough the reflections are (fraction of the image)

    def summary(self) -> dict:
        return {"scene": self.kind, "light": self.light, "ground": self.ground is not None,
                "clearcoat": round(float(self.reflect[BODY]), 4)}


def choose_weighted(rng: np.random.Generator, table) -> str:
    """One name of ((name, weight), ...), drawn with probability proportional to its weight."""
    names, p = zip(*table)
    return str(names[int(rng.choice(len(names), p=np.asarray(p) / sum(p)))])


def apply_light(rng: np.random.Generator, app: Appearance, preset: str) -> Appearance:
    """The instance's lights changed to a preset; 'plain' keeps the first generator's."""
    if preset == "plain":
        return app
    if preset == "sun":   # strong warm key from high up, blue sky ambient, hard shadows
        key = np.array([rng.uniform(-1, 1), rng.uniform(0.8, 2.0), rng.uniform(-1, 1)])
        return replace(app, key_dir=(key / np.linalg.norm(key)).astype(np.float32),
                       key_color=np.array([1.08, 1.0, 0.9], np.float32) * rng.uniform(2.6, 3.6),
                       sky=np.array([0.45, 0.55, 0.75], np.float32) * rng.uniform(0.5, 0.8),
                       fill_color=np.full(3, rng.uniform(0.1, 0.3), np.float32))
    if preset == "overcast":  # weak key, bright even sky: soft look, almost no cast shadow
        s = rng.uniform(0.9, 1.4)
        return replace(app, key_color=app.key_color * np.float32(rng.uniform(0.15, 0.4)),
                       sky=np.array([0.8, 0.82, 0.86], np.float32) * s,
                       ground=np.array([0.35, 0.34, 0.32], np.float32) * s * 0.8,
                       fill_color=np.full(3, rng.uniform(0.3, 0.6), np.float32))
    # studio: neutral, a big soft key and strong fill
    return replace(app, key_color=np.full(3, rng.uniform(1.4, 2.4), np.float32),
                   fill_color=np.full(3, rng.uniform(0.7, 1.3), np.float32),
                   sky=np.full(3, rng.uniform(0.6, 1.0), np.float32),
                   ground=np.full(3, rng.uniform(0.3, 0.5), np.float32))


def ground_tile(rng: np.random.Generator, kind: str, photo: np.ndarray | None) -> np.ndarray:
    """(64, 64, 3) float32 linear albedo tile for a ground of the scene type ``kind``.

    photo: an sRGB (h, w, 3) float crop to use for photo-textured grounds.
    """
    n = 64
    if kind == "studio":   # smooth painted floor: grey to white, faint mottling
        base = np.full(3, rng.uniform(0.08, 0.6)) * rng.uniform(0.95, 1.05, 3)
        noise = cv2.resize(rng.random((4, 4)).astype(np.float32), (n, n))
        return (base[None, None] * (1 + 0.08 * (noise[..., None] - 0.5))).astype(np.float32)
    if kind in ("street", "airport"):   # asphalt / concrete: grey with grain and blotches
        grey = rng.uniform(0.03, 0.2) if kind == "street" else rng.uniform(0.1, 0.3)
        coarse = cv2.resize(rng.random((8, 8)).astype(np.float32), (n, n))
        fine = rng.random((n, n)).astype(np.float32)
        g = grey * (1 + 0.35 * (coarse - 0.5) + 0.3 * (fine - 0.5))
        tile = np.repeat(g[..., None], 3, -1) * rng.uniform(0.95, 1.05, 3)
        if rng.random() < 0.5:   # a painted line across the tile
            w = int(rng.integers(1, 4))
            c = int(rng.integers(0, n - w))
            paint = np.array([0.8, 0.8, 0.75]) if rng.random() < 0.7 else np.array([0.8, 0.6, 0.1])
            tile[:, c:c + w] = paint
        return tile.astype(np.float32)
    if photo is not None:
        return (cv2.resize(photo.astype(np.float32), (n, n), interpolation=cv2.INTER_AREA)
                ** 2.2).astype(np.float32)
    return np.full((n, n, 3), rng.uniform(0.05, 0.4), np.float32) * rng.uniform(0.8, 1.2, 3
                                                                                ).astype(np.float32)


def sample_scene(rng: np.random.Generator, category: str, vertices: np.ndarray,
                 photo_crop) -> tuple[Scene, str]:
    """Draw the instance's scene type, ground and reflections; returns it and a light preset.

    vertices (V, 3) the object's mesh (for its footprint and lowest point);
    photo_crop(rng) gives an sRGB crop for photo-textured grounds.
    """
    from .shading import N_MATERIALS

    kind = choose_weighted(rng, SCENE_TYPES[category])
    light = {"studio": "studio", "sky": str(rng.choice(["sun", "sun", "overcast"]))}.get(
        kind, str(rng.choice(LIGHT_PRESETS)))
    lo, hi = vertices.min(0), vertices.max(0)
    d = float(np.linalg.norm(hi - lo))
    ground = None
    if rng.random() < GROUND_P[category].get(kind, 0.0):
        y = float(lo[1]) - (rng.uniform(0.0, 0.06) * d if category == "airplane" else 0.0)
        shrink = 0.9 if category == "car" else 0.5   # wings do not touch the ground
        cx, cz = (lo[0] + hi[0]) / 2, (lo[2] + hi[2]) / 2
        hx, hz = (hi[0] - lo[0]) / 2 * shrink, (hi[2] - lo[2]) / 2 * shrink
        photo = photo_crop(rng) if kind in ("photo", "abstract") else None
        ground = Ground(
            y=y, tile=ground_tile(rng, kind, photo), tile_size=float(rng.uniform(0.3, 2.0) * d),
            fade=float(rng.uniform(2.0, 8.0) * d),
            footprint=np.array([cx - hx, cx + hx, cz - hz, cz + hz]),
            ao=float(rng.uniform(0.5, 0.9)), ao_radius=float(rng.uniform(0.03, 0.12) * d),
            shadow={"sun": rng.uniform(0.6, 0.85), "overcast": rng.uniform(0.1, 0.25)}.get(
                light, float(rng.uniform(0.3, 0.6))),
            softness=float(rng.uniform(0.5, 2.5) if light == "sun" else rng.uniform(2.0, 5.0)))
    reflect = np.zeros(N_MATERIALS, np.float32)
    coat = rng.uniform(0.2, 1.2)
    reflect[[BODY, ACCENT, WING]] = coat
    reflect[GLASS] = rng.uniform(0.8, 1.5)
    reflect[[RIM, METAL]] = rng.uniform(0.4, 1.0)
    return Scene(kind, light, ground, reflect, float(rng.uniform(0.03, 0.12))), light


# ---------------------------------------------------------------- environment
@dataclass
class Environment:
    """A view's surroundings as seen in reflections (linear RGB)."""

    image: np.ndarray        # (h, w, 3) blurred, small copy of the view's background
    R_cam_world: np.ndarray  # (3, 3) world -> camera rotation
    ground: np.ndarray | None  # (3,) linear colour seen below the horizon, None = no ground


def environment(background: np.ndarray, T_world_cam: np.ndarray, blur: float,
                ground: Ground | None) -> Environment:
    """The Environment of a view from its background (H, W, 3) sRGB float in [0, 1]."""
    small = cv2.resize(background.astype(np.float32), (24, 24), interpolation=cv2.INTER_AREA)
    sigma = max(0.5, blur * 24)
    small = cv2.GaussianBlur(small, (0, 0), sigma, borderType=cv2.BORDER_REFLECT) ** 2.2
    g = ground.lit_colour if ground is not None else None
    return Environment(small.astype(np.float32), T_world_cam[:3, :3].T.astype(np.float32), g)


def reflection(env: Environment, normal: np.ndarray, view: np.ndarray) -> np.ndarray:
    """Linear RGB (N, 3) that surfaces with unit normals (N, 3) mirror toward view (N, 3).

    The mirrored direction is looked up in the blurred background with a
    sphere map in camera axes (directions behind the camera fold onto the
    image, for want of anything better); below the horizon, where there is
    a ground, the ground's colour.
    """
    r = 2 * np.einsum("ij,ij->i", normal, view)[:, None] * normal - view
    rc = r @ env.R_cam_world.T
    h, w = env.image.shape[:2]
    u = np.clip((0.5 + 0.5 * rc[:, 0]) * (w - 1), 0, w - 1).astype(np.int32)
    v = np.clip((0.5 + 0.5 * rc[:, 1]) * (h - 1), 0, h - 1).astype(np.int32)
    out = env.image[v, u]
    if env.ground is not None:
        below = r[:, 1] < 0
        # A soft horizon: blend over a few degrees.
        a = np.clip(-r[:, 1] * 8, 0, 1)[:, None]
        out = np.where(below[:, None], (1 - a) * out + a * env.ground[None], out)
    return out


def fresnel(cos: np.ndarray, f0: float | np.ndarray = 0.04) -> np.ndarray:
    """Schlick's Fresnel reflectance for cosines (N,) between normal and view; f0 scalar or (N,)."""
    return f0 + (1 - f0) * (1 - np.clip(cos, 0, 1)) ** 5


# ---------------------------------------------------------------- ground shading
def ground_colour(ground: Ground, xz: np.ndarray) -> np.ndarray:
    """Albedo (N, 3) linear of ground points xz (N, 2), the tile repeated over the plane."""
    n = ground.tile.shape[0]
    q = (xz / ground.tile_size * n).astype(np.float32)
    # cv2.remap takes maps of fewer than 32767 rows: the points in slices of that many.
    parts = []
    for a in range(0, max(len(q), 1), _REMAP_ROWS):
        mapx = np.ascontiguousarray(q[a:a + _REMAP_ROWS, 0].reshape(-1, 1))
        mapy = np.ascontiguousarray(q[a:a + _REMAP_ROWS, 1].reshape(-1, 1))
        if len(mapx):
            parts.append(cv2.remap(ground.tile, mapx, mapy, cv2.INTER_LINEAR,
                                   borderMode=cv2.BORDER_WRAP).reshape(-1, 3))
    return np.concatenate(parts) if parts else np.zeros((0, 3), ground.tile.dtype)


_REMAP_ROWS = 32000


def contact_shadow(ground: Ground, xz: np.ndarray) -> np.ndarray:
    """(N,) light factor in [1 - ao, 1]: darkest under the footprint, fading outside it."""
    x0, x1, z0, z1 = ground.footprint
    dx = np.maximum(np.maximum(x0 - xz[:, 0], xz[:, 0] - x1), 0)
    dz = np.maximum(np.maximum(z0 - xz[:, 1], xz[:, 1] - z1), 0)
    dist = np.sqrt(dx * dx + dz * dz)
    return 1 - ground.ao * np.exp(-dist / ground.ao_radius)
