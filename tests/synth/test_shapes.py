"""Procedural shapes: canonical frame, keypoints on the surface, real variation."""
from __future__ import annotations

import numpy as np
import pytest

from draco_cli.synth import airplane, car

SEEDS = range(12)


def _build(module, seed, **kw):
    rng = np.random.default_rng(seed)
    return module.build(module.sample_params(rng, **kw) if kw else module.sample_params(rng),
                        diagonal=float(rng.uniform(0.9, 1.1)))


def _surface_distance(shape, points):
    import open3d as o3d

    mesh = o3d.t.geometry.TriangleMesh()
    mesh.vertex.positions = o3d.core.Tensor(shape.vertices.astype(np.float32))
    mesh.triangle.indices = o3d.core.Tensor(shape.triangles.astype(np.int32))
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(mesh)
    return scene.compute_distance(o3d.core.Tensor(points.astype(np.float32))).numpy()


@pytest.mark.parametrize("module", [car, airplane])
@pytest.mark.parametrize("seed", SEEDS)
def test_normalised_box_and_keypoints_on_surface(module, seed):
    shape = _build(module, seed)
    lo, hi = shape.vertices.min(0), shape.vertices.max(0)
    assert np.allclose((lo + hi) / 2, 0, atol=1e-9)
    assert np.isclose(np.linalg.norm(hi - lo), shape.diagonal)
    assert np.isfinite(shape.vertices).all()
    assert len(shape.keypoints) == len(shape.keypoint_names)
    dist = _surface_distance(shape, shape.keypoints)
    assert dist.max() < 2e-3 * shape.diagonal, dict(zip(shape.keypoint_names, dist))


def test_keypoint_counts():
    assert len(car.KEYPOINT_NAMES) >= 16
    assert len(airplane.KEYPOINT_NAMES) >= 12


@pytest.mark.parametrize("seed", SEEDS)
def test_car_keypoints_follow_the_canonical_frame(seed):
    # +y up, +z front, +x = y cross z = the car's left.
    s = _build(car, seed)
    kp = dict(zip(s.keypoint_names, s.keypoints))
    for side in ("left", "right"):
        assert kp[f"headlight_{side}"][2] > kp[f"taillight_{side}"][2]
        assert kp[f"wheel_front_{side}"][2] > kp[f"wheel_rear_{side}"][2]
        assert kp[f"roof_front_{side}"][1] > kp[f"wheel_front_{side}"][1]
    for part in ("wheel_front", "bumper_rear", "roof_rear", "mirror", "headlight"):
        assert kp[f"{part}_left"][0] > 0 > kp[f"{part}_right"][0]


@pytest.mark.parametrize("seed", SEEDS)
def test_airplane_keypoints_follow_the_canonical_frame(seed):
    s = _build(airplane, seed)
    kp = dict(zip(s.keypoint_names, s.keypoints))
    assert kp["nose"][2] > kp["cockpit"][2] > kp["tail"][2]
    assert kp["fin_top"][1] > kp["nose"][1]
    for part in ("wing_tip", "wing_root_front", "stabilizer_tip", "engine"):
        assert kp[f"{part}_left"][0] > 0 > kp[f"{part}_right"][0]
    assert abs(kp["wing_tip_left"][0]) > abs(kp["stabilizer_tip_left"][0])


def _extent_ratios(shape):
    e = shape.vertices.max(0) - shape.vertices.min(0)
    return e / e.max()


def test_car_styles_differ():
    ratios = {style: np.mean([_extent_ratios(_build(car, s, style=style)) for s in range(6)], 0)
              for style in car.STYLES}
    # Height / length: SUVs and pickups tower over sports cars.
    assert ratios["suv"][1] > ratios["sedan"][1] > ratios["sports"][1]
    assert ratios["pickup"][1] > ratios["sports"][1]
    # And the styles are not one shape: every pair differs somewhere.
    names = list(ratios)
    for a in range(len(names)):
        for b in range(a + 1, len(names)):
            assert np.abs(ratios[names[a]] - ratios[names[b]]).max() > 0.01


def test_parameters_vary_within_a_category():
    cars = [car.sample_params(np.random.default_rng(s)) for s in range(40)]
    planes = [airplane.sample_params(np.random.default_rng(s)) for s in range(40)]
    assert {c["style"] for c in cars} == set(car.STYLES)
    assert {p["tail"] for p in planes} == set(airplane.TAILS)
    assert {p["engines"] for p in planes} == set(airplane.ENGINES)
    for key in ("wheel_radius", "roof", "width", "wind_base"):
        vals = np.array([c[key] for c in cars])
        assert vals.std() > 0.05 * vals.mean(), key
    for key in ("wing_span", "wing_sweep", "radius", "fin_height"):
        vals = np.array([p[key] for p in planes])
        assert vals.std() > 0.05 * vals.mean(), key
