"""The isolating pass: the mask predicted again with the background greyed
(draco_cli.segment.isolated, Model(isolate=...), --isolate)."""
from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from draco_cli.segment import isolated, widened


def test_isolated_known_answer_drops_the_region_the_second_pass_let_go():
    first = np.zeros((12, 20), bool)
    first[4:10, 2:9] = True          # the object
    first[4:6, 9:18] = True          # a sign joined to it
    second = np.zeros_like(first)
    second[5:9, 3:8] = True          # the second pass: the object, a pixel thinner
    got = isolated(first, second, radius=1)
    want = np.zeros_like(first)     # the object within 1 px (a 3x3 cross) of the second's;
    want[5:9, 2:9] = True           # the sign, 2 px away or more, let go
    want[4, 3:8] = want[9, 3:8] = True
    assert np.array_equal(got, want)
    assert np.array_equal(isolated(first, second, 0), first & second)


@given(st.integers(0, 2**31 - 1), st.integers(0, 4))
@settings(max_examples=40, deadline=None)
def test_isolated_keeps_a_part_of_the_first_mask_that_grows_with_the_radius(seed, radius):
    rng = np.random.default_rng(seed)
    first, second = rng.uniform(size=(2, 16, 24)) > rng.uniform(0.2, 0.8, 2)[:, None, None]
    got = isolated(first, second, radius)
    assert not (got & ~first).any()
    assert not (first & second & ~got).any()
    assert not (got & ~isolated(first, second, radius + 1)).any()


def test_isolated_refuses_a_negative_radius():
    with pytest.raises(ValueError, match="radius"):
        isolated(np.ones((2, 2), bool), np.ones((2, 2), bool), -1)


pytest.importorskip("onnxruntime")

from draco_cli.runtime import ISOLATION_GREY, Model  # noqa: E402
from clitools import model_copy, small_evaluate  # noqa: E402


def test_model_isolates_as_the_card_or_the_caller_says(tiny_models, tmp_path):
    plain = model_copy(tiny_models["full"], tmp_path, "plain")
    on = model_copy(tiny_models["full"], tmp_path, "on", test_time={"isolate": True})
    assert not Model(str(plain)).isolate and Model(str(on)).isolate
    assert not Model(str(on), isolate=False).isolate
    assert Model(str(plain), isolate=True).isolate


def test_the_second_pass_sees_grey_around_the_first_mask_and_changes_only_the_foreground(
        tiny_models, monkeypatch):
    """A stand-in network: every pixel that is not grey is the object, and on the first
    pass a grey sign above it too. The second pass, on the photo greyed outside the
    first's foreground, lets the sign go."""
    net = Model(str(tiny_models["full"]), grabcut=False)
    seen = []

    def infer(inputs, batch):
        out = []
        for x, box in inputs:
            seen.append(x.copy())
            obj = np.abs(x - ISOLATION_GREY).max(-1) > 0.02
            first_call = len(seen) == 1
            mask = (obj | first_call * sign_small).astype(np.float32)
            out.append({"depth": np.ones(x.shape[:2], np.float32), "mask": mask,
                        "nocs": np.full(x.shape, 0.5, np.float32), "box": box})
        return out

    photo = np.full((64, 64, 3), ISOLATION_GREY, np.float32)
    photo[20:44, 10:40] = 0.2                      # the object
    sign_small = np.zeros((64, 64), bool)
    sign_small[10:16, 40:60] = True                # what only the first pass calls object
    monkeypatch.setattr(net, "_infer", infer)
    plain = net.predict([photo])[0]
    net.set_isolate(True)
    seen.clear()
    iso = net.predict([photo])[0]
    assert len(seen) == 2
    outside = ~plain.foreground
    assert np.allclose(seen[1][outside], ISOLATION_GREY)
    assert plain.foreground[10:16, 45:60].all() and not iso.foreground[10:16, 45:60].any()
    assert iso.foreground[20:44, 10:40].all()
    assert not (iso.foreground & ~plain.foreground).any()
    for key in ("depth", "mask", "nocs"):
        assert np.array_equal(iso[key], plain[key])
    assert np.array_equal(iso.pose_pixels, plain.pose_pixels)


def test_export_records_isolate_in_the_card(tiny_models, tmp_path, capsys):
    from clitools import run

    model = model_copy(tiny_models["full"], tmp_path, "m")
    graph = model.read_bytes()
    for flag, want in (("--isolate", True), ("--no-isolate", False)):
        code, _, err = run(["export", model, "-o", model, flag], capsys)
        assert code == 0, err
        assert model.read_bytes() == graph
        assert json.loads(model.with_suffix(".json").read_text())["test_time"] == {
            "isolate": want}
        assert Model(str(model)).isolate is want


def test_evaluate_isolates_the_masks_and_keeps_the_pose(tiny_models, rendered, tmp_path,
                                                        monkeypatch):
    """An isolating pass that lets every pixel go leaves nothing to score for NOCS;
    pose, from the first pass's pixels, is measured as without it."""
    import draco_cli.segment as segment

    calls = []

    def none_kept(first, second, radius):
        calls.append(radius)
        return np.zeros_like(first)
    monkeypatch.setattr(segment, "isolated", none_kept)
    summary = {}
    for flag in ("--no-isolate", "--isolate"):
        summary[flag] = small_evaluate(tiny_models["fg"], rendered["car"], tmp_path / flag,
                                       flag)
        assert (len(calls) > 0) == (flag == "--isolate")
    on, off = summary["--isolate"], summary["--no-isolate"]
    assert on["views"] == 0 < off["views"]
    assert on["pose_map"] == off["pose_map"]


def test_predict_writes_the_isolated_mask(tiny_models, tmp_path, capsys):
    from clitools import run
    from draco_cli.files import read_mask, read_photo

    rng = np.random.default_rng(3)
    photo = tmp_path / "p.png"
    cv2.imwrite(str(photo), rng.integers(0, 256, (48, 72, 3), dtype=np.uint8))
    model = model_copy(tiny_models["full"], tmp_path, "m")
    masks = {}
    for flag in ("--isolate", "--no-isolate"):
        code, _, err = run(["predict", photo, "--out", tmp_path / f"n{flag}.png", "--mask",
                            tmp_path / f"m{flag}.png", "--model", model, flag], capsys)
        assert code == 0, err
        masks[flag] = read_mask(tmp_path / f"m{flag}.png")
    img = read_photo(photo)
    assert np.array_equal(masks["--no-isolate"], Model(str(model)).predict([img])[0].foreground)
    assert np.array_equal(masks["--isolate"],
                          Model(str(model), isolate=True).predict([img])[0].foreground)
    assert not (masks["--isolate"] & ~masks["--no-isolate"]).any()


def test_pose_and_fuse_run_the_isolating_pass_only_when_asked(tiny_models, rendered,
                                                              tmp_path, capsys, monkeypatch):
    """`draco pose` gives the same pose with and without --isolate (the pass changes only
    the foreground), and `draco fuse --isolate` runs it once per photo."""
    from clitools import run

    calls = []
    original = Model._isolated

    def counted(self, *args):
        calls.append(1)
        return original(self, *args)
    monkeypatch.setattr(Model, "_isolated", counted)
    folder = rendered["car"] / "car_00000"
    model = tiny_models["fg"]
    poses = {}
    for flag in ("--no-isolate", "--isolate"):
        calls.clear()
        code, _, err = run(["pose", folder / "002.rgb.png", "-K", folder / "cameras.json",
                            "--model", model, "--out", tmp_path / f"p{flag}.json", flag],
                           capsys)
        assert code == 0, err
        assert len(calls) == (flag == "--isolate")
        poses[flag] = json.loads((tmp_path / f"p{flag}.json").read_text())
    assert poses["--isolate"]["rotation"] == poses["--no-isolate"]["rotation"]
    calls.clear()
    photos = [folder / f"00{k}.rgb.png" for k in range(3)]
    code, _, err = run(["fuse", *photos, "-o", tmp_path / "c.ply", "--model", model,
                        "--isolate", "-q"], capsys)
    assert code == 0, err
    assert len(calls) == 3 and (tmp_path / "c.ply").is_file()


def test_widened_known_answer():
    from draco_cli.segment import widened

    m = np.zeros((7, 7), bool)
    m[3, 3] = True
    assert np.array_equal(widened(m, 0), m)
    want = np.zeros_like(m)           # a 3 x 3 disc: the cross
    want[2:5, 3] = want[3, 2:5] = True
    assert np.array_equal(widened(m, 1), want)
    want = np.zeros_like(m)           # 5 x 5: OpenCV's disc, 17 pixels
    want[1:6, 3] = True
    want[2:5, 1:6] = True
    assert np.array_equal(widened(m, 2), want)
    with pytest.raises(ValueError, match="radius"):
        widened(m, -1)


def test_a_model_trained_for_the_grey_backdrop_takes_the_second_pass_maps(
        tiny_models, tmp_path, monkeypatch):
    """A card whose training says isolate > 0: the second pass sees the photo greyed
    outside the widened first foreground, and its depth, mask and NOCS replace the
    first's (pose follows them)."""
    card = json.loads(tiny_models["full"].with_suffix(".json").read_text())
    trained = model_copy(tiny_models["full"], tmp_path, "iso",
                         training={**card.get("training", {}), "isolate": 0.5})
    net = Model(str(trained), grabcut=False, isolate=True)
    assert net.isolation_trained and not Model(str(tiny_models["full"])).isolation_trained
    seen = []

    def infer(inputs, batch):
        out = []
        for x, box in inputs:
            seen.append(x.copy())
            second = len(seen) == 2
            obj = np.abs(x - ISOLATION_GREY).max(-1) > 0.02
            mask = (obj & ~(second * sign_small)).astype(np.float32)
            out.append({"depth": np.full(x.shape[:2], 1.0 + second, np.float32),
                        "mask": mask, "nocs": np.full(x.shape, 0.25 + 0.5 * second,
                                                      np.float32), "box": box})
        return out

    photo = np.full((64, 64, 3), ISOLATION_GREY, np.float32)
    photo[20:44, 10:40] = 0.2
    photo[10:20, 40:60] = 0.8                      # a sign the first pass joins
    sign_small = np.zeros((64, 64), bool)
    sign_small[10:20, 40:60] = True
    monkeypatch.setattr(net, "_infer", infer)
    iso = net.predict([photo])[0]
    assert len(seen) == 2
    first = np.abs(photo - ISOLATION_GREY).max(-1) > 0.02
    ring = widened(first, 4) & ~first
    assert np.allclose(seen[1][~widened(first, 4)], ISOLATION_GREY)
    assert np.array_equal(seen[1][ring], photo[ring])              # widened, not cut
    assert np.all(iso.depth == 2.0) and np.all(iso.nocs == 0.75)
    assert iso.foreground[20:44, 10:40].all() and not iso.foreground[10:20, 40:60].any()
    assert np.array_equal(iso.pose_pixels, iso.foreground)


def test_isolate_variants_runs_every_backdrop_through_the_pass(tiny_models, tmp_path,
                                                               monkeypatch, capsys):
    """benchmarks/isolate_variants.py on a one-photo realdev folder, with a stand-in
    network (bright pixels are the object): every backdrop reaches the pass, and the
    photo's bright square is found whatever replaces its background."""
    import sys
    from pathlib import Path

    import draco_cli.runtime as rt

    root = tmp_path / "realdev"
    (root / "carvana").mkdir(parents=True)
    (root / "carvana" / "views.csv").write_text("image,car,view,azimuth_deg\n")
    for sub in ("images", "masks"):
        (root / "wild" / "car" / sub).mkdir(parents=True)
    photo = np.full((48, 64, 3), 50, np.uint8)
    photo[10:30, 20:44] = 230
    cv2.imwrite(str(root / "wild" / "car" / "images" / "p.png"), photo)
    cv2.imwrite(str(root / "wild" / "car" / "masks" / "p.mask.png"),
                (photo[..., 0] > 128).astype(np.uint8) * 255)

    def infer(self, inputs, batch):
        return [{"depth": np.ones(x.shape[:2], np.float32),
                 "mask": (x.mean(-1) > 0.7).astype(np.float32),
                 "nocs": np.full(x.shape, 0.5, np.float32), "box": box} for x, box in inputs]
    monkeypatch.setattr(rt.Model, "_infer", infer)
    calls = []
    grey = rt.isolation_backdrop
    monkeypatch.setattr(rt, "isolation_backdrop",
                        lambda img, keep: calls.append(1) or grey(img, keep))
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import isolate_variants

    for variant, backdrop in (("maps", "grey"), ("maps", "wall-flat"), ("maps", "flat"),
                              ("front", "grey")):
        out = tmp_path / f"{backdrop}.json"
        monkeypatch.setattr(sys, "argv", [
            "isolate_variants.py", "--variant", variant, "--keep", "0", "--backdrop", backdrop,
            "--", "--data", str(root), "--car-model", str(tiny_models["full"]), "--sources",
            "wild/car", "--no-grabcut", "--no-flip", "--json", str(out)])
        isolate_variants.main()
        got = json.loads(out.read_text())
        assert got["options"]["isolate"]["car"] is True
        assert got["sources"]["wild/car"]["mask_iou"] == 1.0, backdrop
    assert len(calls) == 2          # the grey backdrop through the runtime's own function
    capsys.readouterr()


def test_front_from_turns_the_first_pose_only_where_the_second_disagrees(monkeypatch):
    from pathlib import Path

    from draco_cli.geometry.pose import Pose

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from isolate_variants import front_from
    from real_photos import azimuth

    def yaw(deg):
        c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
        return Pose(np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]), np.zeros(3), 1.0,
                    np.ones(3), 1.0, 10)

    p = yaw(30)
    assert front_from(p, yaw(70), 120) is p                       # 40 deg apart: kept
    turned = front_from(p, yaw(30 + 170), 120)                    # 170 apart: turned
    assert abs(azimuth(turned.R) - azimuth(p.R)) % 360 == pytest.approx(180)
    assert np.allclose(turned.R[:, 1], p.R[:, 1]) and np.allclose(turned.t, p.t)
    assert front_from(p, yaw(30 + 130), 150) is p                 # within the threshold
