"""The randomized generator: ground truth stays exact, stages are independent and seeded."""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from draco_cli.geometry.camera import backproject, project, transform
from draco_cli.dataset import load_dataset, load_instance
from draco_cli.synth.framing import Framing, framed_pose, sample_framings
from draco_cli.synth.generate import (STAGES, RenderError, RenderSettings, parse_stages,
                                      render_dataset)
from clitools import background_only_differences, file_digests  # noqa: E402

DR = {"car": RenderSettings("car", 3, 16, 96, 80, seed=21),
      "airplane": RenderSettings("airplane", 3, 16, 96, 80, seed=21)}


@pytest.fixture(scope="module")
def rendered_dr(tmp_path_factory):
    roots = {}
    for cat, s in DR.items():
        roots[cat] = tmp_path_factory.mktemp(f"dr-{cat}") / "data"
        render_dataset(s, roots[cat])
    return roots


@pytest.mark.parametrize("category", DR)
def test_ground_truth_is_exact_under_randomization(rendered_dr, category):
    # Depth, pose and NOCS agree on every visible pixel: occluders and bands
    # removed what they hide, framing moved only the camera.
    info = load_dataset(rendered_dr[category])
    for name in info.instances:
        d = load_instance(info, name)
        for v in range(len(d.rgb)):
            m = d.mask[v]
            assert m.sum() > 0, (name, v)
            X = transform(d.T_world_cam[v], backproject(d.depth[v], d.K))[m]
            Y = (d.nocs[v][m] - 0.5) * d.diagonal
            assert np.linalg.norm(X - Y, axis=1).max() < 4e-3 * d.diagonal


def test_visible_keypoints_lie_on_the_mask(rendered_dr):
    info = load_dataset(rendered_dr["car"])
    from draco_cli.dataset import load_cameras

    on, total = 0, 0
    for name in info.instances:
        d = load_instance(info, name, ground_truth=False)
        _, _, kps = load_cameras(info, name)
        for v in range(len(d.rgb)):
            vis = kps[v][:, 2] > 0
            u = np.clip(np.rint(kps[v][vis, 0]).astype(int), 0, d.mask.shape[2] - 1)
            w = np.clip(np.rint(kps[v][vis, 1]).astype(int), 0, d.mask.shape[1] - 1)
            # Within a pixel of the mask (keypoints sit on the surface, some at its rim).
            dil = cv2.dilate(d.mask[v].astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
            on += dil[w, u].sum()
            total += vis.sum()
    assert total > 0 and on / total > 0.97


def test_framing_varies_size_position_and_intrinsics(rendered_dr):
    info = load_dataset(rendered_dr["car"])
    fx, sizes, centres = set(), [], []
    for name in info.instances:
        d = load_instance(info, name, ground_truth=False)
        fx.add(round(float(d.K[0, 0]), 3))
        for m in d.mask:
            ys, xs = np.nonzero(m)
            sizes.append(max(np.ptp(xs), np.ptp(ys)) / min(m.shape))
            centres.append(xs.mean() / m.shape[1])
    assert len(fx) == len(info.instances)          # one field of view per instance
    assert min(sizes) < 0.35 and max(sizes) > 0.6
    assert np.std(centres) > 0.08                  # not always centred


def test_same_seed_same_bytes_and_stage_independence(tmp_path):
    s = RenderSettings("car", 2, 3, 48, 40, seed=5)
    render_dataset(s, tmp_path / "a")
    render_dataset(s, tmp_path / "b", workers=2)
    assert file_digests(tmp_path / "a") == file_digests(tmp_path / "b")
    # Each stage draws from its own stream: turning the camera stage off leaves
    # the geometry (masks, depth) of every view unchanged.
    render_dataset(RenderSettings("car", 2, 3, 48, 40, seed=5,
                                  randomize=tuple(x for x in STAGES if x != "camera")),
                   tmp_path / "c")
    for p in (tmp_path / "a").rglob("*.depth.png"):
        q = tmp_path / "c" / p.relative_to(tmp_path / "a")
        assert p.read_bytes() == q.read_bytes()
    rgb_a = sorted((tmp_path / "a").rglob("*.rgb.png"))
    assert any(p.read_bytes() != (tmp_path / "c" / p.relative_to(tmp_path / "a")).read_bytes()
               for p in rgb_a)


def test_parse_stages():
    assert parse_stages("all") == STAGES
    assert parse_stages("none") == ()
    assert parse_stages("camera, framing") == ("framing", "camera")
    with pytest.raises(RenderError, match="unknown stage 'fog'"):
        parse_stages("framing,fog")


def test_framed_pose_puts_the_object_where_asked():
    K = np.array([[100.0, 0, 63.5], [0, 100.0, 63.5], [0, 0, 1]])
    pts = np.random.default_rng(0).uniform(-0.3, 0.3, (200, 3))
    direction = np.array([0.3, 0.4, 0.866])
    direction /= np.linalg.norm(direction)
    for size, centre, roll in ((0.5, (0.0, 0.0), 0.0), (0.3, (20.0, -10.0), 0.2)):
        T = framed_pose(direction, pts, K, 128, 128, Framing(size, centre, roll), 0.1)
        uv, z = project(np.zeros((1, 3)), K, T)
        assert np.allclose(uv[0], [63.5 + centre[0], 63.5 + centre[1]], atol=1e-6)
        uvp, _ = project(pts, K, T)
        extent = np.ptp(uvp, axis=0).max() / 128
        assert abs(extent - size) < 0.1 * size   # extent ~ 1 / distance


def test_sample_framings_ranges():
    fr = sample_framings(np.random.default_rng(3), 2000, 128, 128)
    sizes = np.array([f.size for f in fr])
    assert sizes.min() >= 0.15 - 1e-9 and sizes.max() <= 1.35 + 1e-9
    assert np.percentile(sizes, 10) < 0.35 and np.percentile(sizes, 90) > 0.7
    assert max(abs(f.roll) for f in fr) > np.radians(4)


def test_paint_follows_the_fleet_and_changes_only_colours():
    from draco_cli.synth.paint import AIRPLANE_WHITE, AUTO_NEUTRAL, repaint
    from draco_cli.synth.shading import ACCENT, BODY, HEADLIGHT, TAILLIGHT, sample_appearance

    pts = np.random.default_rng(0).uniform(-0.5, 0.5, (50, 3))
    car = sample_appearance(np.random.default_rng(1), "car", pts, 1.0)
    plane = sample_appearance(np.random.default_rng(2), "airplane", pts, 1.0)
    n, neutral, white, red_tail = 2000, 0, 0, 0
    for i in range(n):
        c = repaint(np.random.default_rng([3, i]), "car", car)
        body = c.albedo[BODY]
        neutral += np.ptp(body) < 0.1 * max(body.max(), 1e-3)
        assert np.array_equal(c.albedo[ACCENT], body)          # a car's accents are its body
        tail = c.albedo[TAILLIGHT]
        red_tail += tail[0] > 4 * max(tail[1], tail[2], 1e-3)
        assert c.albedo[HEADLIGHT].min() > 0.2
        p = repaint(np.random.default_rng([4, i]), "airplane", plane)
        white += p.albedo[BODY].min() > 0.7
        # Only colours change: lights, texture and materials stay the instance's.
        assert np.array_equal(c.key_dir, car.key_dir) and np.array_equal(c.decals, car.decals)
        assert np.array_equal(c.shininess, car.shininess)
    # Saturated hues can come out near grey too (low saturation draws): a little above.
    assert AUTO_NEUTRAL - 0.03 < neutral / n < AUTO_NEUTRAL + 0.06
    assert red_tail == n
    assert AIRPLANE_WHITE - 0.04 < white / n < AIRPLANE_WHITE + 0.04
    # The first generator's appearance is not touched.
    assert car.albedo[BODY].tolist() == sample_appearance(
        np.random.default_rng(1), "car", pts, 1.0).albedo[BODY].tolist()


def test_signage_reads_left_to_right_and_stands_where_asked():
    from draco_cli.geometry.camera import look_at
    from draco_cli.synth.backgrounds import view_directions
    from draco_cli.synth.signage import add_signage, chart_resolution, wall_coordinates

    K = np.array([[110.0, 0, 63.5], [0, 110.0, 63.5], [0, 0, 1]])
    # A camera at the object's height looking at it: the horizon crosses the image centre.
    T = look_at(np.array([0.0, 0.0, 3.0]), np.zeros(3))
    el, az = view_directions(K, T, 128, 128)
    mx, my, (cw, ch), ppr = wall_coordinates(el, az, 110.0)
    assert mx[64, 127] > mx[64, 0] and my[0, 64] < my[127, 64]    # right is right, up is up
    assert cw >= mx.max() and ch >= my.max() and ppr == 220.0
    # A large render near the zenith (every azimuth in view) keeps its chart bounded.
    el_big, dz_big = np.meshgrid(np.linspace(0.5, 1.5, 4), np.linspace(-np.pi, np.pi, 4))
    assert chart_resolution(el_big, dz_big, 3000.0) == pytest.approx(4096 / (2 * np.pi))
    bg = np.full((128, 128, 3), 0.5, np.float32)
    out = [add_signage(np.random.default_rng(k), bg, el, az, 110.0, 0.0) for k in range(40)]
    assert np.array_equal(out[3], add_signage(np.random.default_rng(3), bg, el, az, 110.0, 0.0))
    changed = np.mean([np.abs(o - bg).max(-1) > 0.05 for o in out], 0)     # (H, W) share
    # Letters stand on baselines from a few degrees below the horizon upward, at most
    # 12 + 14 deg above it (the top of the tallest letters): nothing near the bottom edge.
    rows = changed.mean(1)
    bottom = 64 + int(np.tan(np.radians(8)) * 110)
    assert rows[:64].sum() > 5 * rows[bottom:].sum() and rows[bottom + 10:].max() == 0
    assert all(o.min() >= 0 and o.max() <= 1 for o in out)


def test_signage_changes_only_the_background(tmp_path):
    # The signage stage draws from its own stream and paints behind the object: off,
    # every mask, depth and NOCS map is the same; on, some views' RGB differs, and only
    # off the object (occluders and the camera stage off, which would touch it).
    base = ("framing", "scene", "background")
    for name, stages in (("a", base + ("signage",)), ("b", base)):
        render_dataset(RenderSettings("car", 3, 6, 64, 64, seed=8, randomize=stages),
                       tmp_path / name)
    assert background_only_differences(tmp_path / "a", tmp_path / "b") > 0


def test_vary_proportions_moves_the_greenhouse_of_cars_with_a_trunk():
    from draco_cli.synth import car

    for i in range(60):
        rng = np.random.default_rng([12, i])
        p = car.sample_params(rng)
        q = car.vary_proportions(np.random.default_rng([13, i]), p)
        if p["style"] not in car.TRUNK_STYLES:
            assert q == p
            continue
        d = q["wind_base"] - p["wind_base"]
        lo, hi = car.GREENHOUSE_SHIFT
        assert lo <= d <= hi
        assert np.isclose(q["roof_front"] - p["roof_front"], d)
        assert np.isclose(q["roof_rear"] - p["roof_rear"], d)
        # Shorter hood, longer (or as long) trunk deck; the profile's knots stay in order.
        assert q["cabin_rear"] >= p["cabin_rear"] - 1e-12
        assert -0.47 <= q["cabin_rear"] < q["roof_rear"] < q["roof_front"] < q["wind_base"] < 0.46
        assert {k: v for k, v in q.items() if k not in ("wind_base", "roof_front", "roof_rear",
                                                        "cabin_rear")} == \
            {k: v for k, v in p.items() if k not in ("wind_base", "roof_front", "roof_rear",
                                                     "cabin_rear")}
        a, b = car.build(p, 1.0), car.build(q, 1.0)
        # The body keeps its length (the scale to the diagonal moves by the roof's shift).
        assert np.isclose(np.ptp(a.vertices[:, 2]), np.ptp(b.vertices[:, 2]), rtol=1e-3)


def test_proportions_stage_changes_only_cars_with_a_trunk(tmp_path):
    import json

    from draco_cli.synth.car import TRUNK_STYLES

    assert set(TRUNK_STYLES) == {"sedan", "sports"}

    base = ("framing",)
    for name, stages in (("on", base + ("proportions",)), ("off", base)):
        render_dataset(RenderSettings("car", 6, 2, 48, 40, seed=5, randomize=stages),
                       tmp_path / name)
    styles = set()
    for inst in sorted((tmp_path / "off").glob("car_*")):
        meta = json.loads((inst / "instance.json").read_text())
        style = meta["params"]["style"]
        styles.add(style)
        other = tmp_path / "on" / inst.name
        same = all(p.read_bytes() == (other / p.name).read_bytes()
                   for p in sorted(inst.glob("*.depth.png")))
        assert same == (style not in TRUNK_STYLES), style
    # The seed draws both kinds, so both branches above ran.
    assert styles & set(TRUNK_STYLES) and styles - set(TRUNK_STYLES)
