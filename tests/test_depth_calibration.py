"""The depth scale from camera poses: known answers, properties, the fit on renders, the
card and the export option."""
from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from clitools import model_copy, one_line, run, small_evaluate
from draco_cli.dataset import load_dataset, load_instance
from draco_cli.depth_calibration import fit_depth_scale
from draco_cli.geometry.camera import look_at
from draco_cli.geometry.depth_scale import consistent_scale
from draco_cli.maps import Maps
from draco_cli.runtime import Model, ModelError


def orbit(n: int, centre, radius: float = 1.5, height: float = 0.4) -> np.ndarray:
    """(n, 4, 4) cameras on a circle around centre, looking at it."""
    c = np.asarray(centre, float)
    return np.stack([look_at(c + [radius * np.sin(a), height, radius * np.cos(a)], c)
                     for a in np.linspace(0, 2 * np.pi, n, endpoint=False)])


def centres_in_cameras(T: np.ndarray, point) -> np.ndarray:
    """(V, 3) the world point seen from each camera of T (V, 4, 4)."""
    inv = np.linalg.inv(T)
    return np.einsum("vij,j->vi", inv[:, :3, :3], np.asarray(point, float)) + inv[:, :3, 3]


def test_depth_too_far_by_b_gives_one_over_b():
    T = orbit(12, [0.3, 0.0, -0.2])
    t = centres_in_cameras(T, [0.3, 0.0, -0.2])
    assert consistent_scale(T, t) == pytest.approx(1.0, abs=1e-12)
    assert consistent_scale(T, 1.04 * t) == pytest.approx(1 / 1.04, abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(b=st.floats(0.6, 1.6), n=st.integers(3, 20), angle=st.floats(-np.pi, np.pi),
       shift=st.tuples(*[st.floats(-5, 5)] * 3))
def test_scale_ignores_where_the_world_is(b, n, angle, shift):
    """A rigid change of world coordinates moves cameras and object together: same k."""
    T = orbit(n, [0, 0, 0], radius=2.0)
    t = centres_in_cameras(T, [0, 0, 0]) * b
    c, s = np.cos(angle), np.sin(angle)
    G = np.eye(4)
    G[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    G[:3, 3] = shift
    assert consistent_scale(G @ T, t) == pytest.approx(1 / b, rel=1e-9)


def test_no_scale_from_one_view_or_a_still_camera():
    T = orbit(4, [0, 0, 0])
    with pytest.raises(ValueError, match="2 views"):
        consistent_scale(T[:1], np.ones((1, 3)))
    with pytest.raises(ValueError, match="do not vary"):
        consistent_scale(np.stack([T[0]] * 3), np.tile([0.0, 0.0, 1.5], (3, 1)))
    with pytest.raises(ValueError, match="expected"):
        consistent_scale(T, np.ones((3, 3)))


class GroundTruthNet:
    """Stands in for a runtime.Model: the rendered views' own NOCS and mask, their depth
    too far by a factor, times depth_scale as the runtime applies it."""

    def __init__(self, info, factor: float):
        self.depth_scale, self.ransac_threshold, self.factor = 1.0, None, factor
        self.views = {}
        for name in info.split("val") + info.split("train"):
            d = load_instance(info, name)
            for v in range(len(d.rgb)):
                key = (d.rgb[v].astype(np.float32) / 255).tobytes()
                self.views[key] = (d.depth[v], d.mask[v], d.nocs[v])

    def predict(self, images, focals):
        out = []
        for im in images:
            depth, mask, nocs = self.views[np.asarray(im, np.float32).tobytes()]
            out.append(Maps(depth * self.factor * self.depth_scale, mask.astype(np.float32),
                            np.where(mask[..., None], nocs, 0.0)))
        return out


def test_fit_on_renders_finds_the_depth_factor(rendered):
    info = load_dataset(rendered["car"])
    net = GroundTruthNet(info, 1.05)
    net.depth_scale = 0.5                       # a card's old scale is not part of the fit
    fitted = fit_depth_scale(net, info, "val", every=3)
    assert fitted["scale"] == pytest.approx(1 / 1.05, rel=2e-3)
    assert fitted["instances"] == len(info.split("val")) and net.depth_scale == 0.5
    assert fitted["fitted_on"].endswith(":val")


def test_runtime_applies_the_cards_scale(tiny_models, tmp_path):
    img = np.random.default_rng(0).random((48, 64, 3)).astype(np.float32)
    plain = Model(str(tiny_models["full"]), threads=1).predict([img], [60.0])[0]
    scaled = model_copy(tiny_models["full"], tmp_path, "m", depth_calibration={"scale": 0.9})
    got = Model(str(scaled), threads=1).predict([img], [60.0])[0]
    np.testing.assert_allclose(got.depth, 0.9 * plain.depth, rtol=1e-6)
    np.testing.assert_array_equal(got.mask, plain.mask)


@pytest.mark.parametrize("bad", [3.0, "0.9", True, None])
def test_a_bad_scale_in_the_card_is_one_line(tiny_models, tmp_path, bad):
    path = model_copy(tiny_models["full"], tmp_path, "m", depth_calibration={"scale": bad})
    with pytest.raises(ModelError, match="depth_calibration.scale") as e:
        Model(str(path), threads=1)
    assert "\n" not in str(e.value)


def test_export_option_errors(tiny_models, rendered, tmp_path, capsys):
    out = tmp_path / "x.onnx"
    code, _, err = run(["export", tiny_models["fg"], "-o", out, "--depth-calibration",
                        tmp_path / "nowhere"], capsys)
    assert code == 2 and not out.exists() and not out.with_suffix(".json").exists()
    one_line(err, "--depth-calibration")
    code, _, err = run(["export", tiny_models["fg"], "-o", out, "--int8", "--calib-data",
                        rendered["car"], "--depth-calibration", rendered["car"]], capsys)
    assert code == 2 and not out.exists()
    one_line(err, "--depth-calibration")


def test_export_refuses_poses_that_disagree(tiny_models, rendered, tmp_path, capsys):
    """The tiny random net's poses are noise: no calibration, the error the last line,
    nothing written."""
    out = tmp_path / "x.onnx"
    code, _, err = run(["export", tiny_models["fg"], "-o", out, "--depth-calibration",
                        rendered["car"]], capsys)
    assert code == 2 and not out.exists() and not out.with_suffix(".json").exists()
    last = err.strip().splitlines()[-1]
    assert last.startswith("draco export: error: --depth-calibration") and "disagree" in last


def test_export_records_the_fit_and_keeps_the_graph(tiny_models, rendered, tmp_path, capsys,
                                                     monkeypatch):
    import draco_cli.depth_calibration as calibration

    fitted = {"scale": 0.97, "fitted_on": f"{rendered['car']}:val", "every": 1,
              "instances": 3, "interquartile": [0.96, 0.98], "method": "test"}
    monkeypatch.setattr(calibration, "fit_depth_scale", lambda *a, **k: dict(fitted))
    out = tmp_path / "x.onnx"
    code, stdout, err = run(["export", tiny_models["fg"], "-o", out, "--depth-calibration",
                             rendered["car"], "--ransac-threshold", "0.05"], capsys)
    assert code == 0, err
    assert out.read_bytes() == tiny_models["fg"].read_bytes()
    card = json.loads(out.with_suffix(".json").read_text())
    assert card["depth_calibration"] == fitted and card["pose"]["ransac_threshold"] == 0.05
    assert "scale 0.9700" in stdout
    assert Model(str(out), threads=1).depth_scale == 0.97


def test_export_fits_on_the_split_asked_for(tiny_models, rendered, tmp_path, capsys,
                                            monkeypatch):
    """--depth-calibration-split train reaches the fit and the card; test is refused, and the
    option alone is refused, each with nothing written."""
    import draco_cli.depth_calibration as calibration

    seen = []

    def fit(net, info, split, **kw):
        seen.append(split)
        return {"scale": 0.98, "fitted_on": f"{info.root}:{split}", "every": 1,
                "instances": len(info.split(split)), "interquartile": [0.97, 0.99],
                "method": "test"}

    monkeypatch.setattr(calibration, "fit_depth_scale", fit)
    out = tmp_path / "x.onnx"
    code, stdout, err = run(["export", tiny_models["fg"], "-o", out, "--depth-calibration",
                             rendered["car"], "--depth-calibration-split", "train"], capsys)
    assert code == 0, err
    card = json.loads(out.with_suffix(".json").read_text())
    assert seen == ["train"] and card["depth_calibration"]["fitted_on"].endswith(":train")
    assert f"{rendered['car']}:train" in stdout
    for args in (["--depth-calibration", rendered["car"], "--depth-calibration-split", "test"],
                 ["--depth-calibration-split", "train", "--ransac-threshold", "0.05"]):
        bad = tmp_path / "bad.onnx"
        code, _, err = run(["export", tiny_models["fg"], "-o", bad, *args], capsys)
        assert code == 2 and not bad.exists() and not bad.with_suffix(".json").exists()
        one_line(err, "--depth-calibration-split")
    assert seen == ["train"]


def test_evaluate_report_says_the_depth_is_scaled(tiny_models, rendered, tmp_path):
    scaled = model_copy(tiny_models["fg"], tmp_path, "m", depth_calibration={"scale": 0.9})
    small_evaluate(scaled, rendered["car"], tmp_path / "r")
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert metrics["depth_scale"] == 0.9
    assert "Model depth times 0.9000" in (tmp_path / "r" / "report.md").read_text()


def test_models_lists_each_calibration(capsys):
    from draco_cli.runtime import shipped_models

    code, out, _ = run(["models"], capsys)
    assert code == 0
    lines = {ln.split()[0]: ln for ln in out.splitlines() if ln.strip()}
    for name, path in shipped_models().items():
        k = json.loads(path.with_suffix(".json").read_text()).get(
            "depth_calibration", {}).get("scale", 1.0)
        assert (f"depth x{k:.3f}" in lines[name]) == (k != 1.0), lines[name]
