"""The randomized generator: ground truth stays exact, stages are independent and seeded."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from draco_cli.geometry.camera import backproject, project, transform
from draco_cli.dataset import load_dataset, load_instance
from draco_cli.synth.framing import Framing, framed_pose, sample_framings
from draco_cli.synth.generate import (STAGES, RenderError, RenderSettings, parse_stages,
                                      render_dataset)
from clitools import file_digests  # noqa: E402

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
