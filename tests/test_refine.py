"""Finding the object first: crop-box maths (known answers), the two-pass runtime, the CLI."""
from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

import draco_cli
from draco_cli import refine as R
from clitools import run  # noqa: E402

EXAMPLE = Path(draco_cli.__file__).parent / "examples" / "car_a.png"


# ---------------------------------------------------------------- box maths
def test_square_crop_known_answers():
    # margin 0: the longer side, the shorter one centred
    assert R.square_crop((10, 20, 30, 10), 0.0) == (10, 10, 30, 30)
    # margin 0.5 adds half the longer side on each side: 30 * 2 = 60, past the photo's corner
    assert R.square_crop((10, 20, 30, 10), 0.5) == (-5, -5, 60, 60)
    # rounding of the side, then floor division: the odd leftover pixel goes up
    assert R.square_crop((0, 0, 3, 2), 0.0) == (0, -1, 3, 3)
    assert R.square_crop((4, 4, 10, 10), 0.17) == (2, 2, 13, 13)      # round(13.4) = 13
    # the box sits dy * side below the crop's centre
    assert R.square_crop((0, 0, 10, 10), 0.0, dy=0.1) == (0, -1, 10, 10)
    assert R.square_crop((0, 0, 10, 10), 0.5, dy=0.062) == (-5, -6, 20, 20)


def test_square_crop_clamps_to_the_minimum_side():
    assert R.square_crop((5, 5, 2, 2), 0.2, min_side=12) == (0, 0, 12, 12)
    assert R.square_crop((5, 5, 2, 2), 0.2, min_side=1) == (4, 4, 3, 3)   # round(2.8), floor
    with pytest.raises(ValueError, match="positive"):
        R.square_crop((0, 0, 0, 4), 0.2)


def test_mask_box_takes_the_largest_component():
    mask = np.zeros((20, 30), bool)
    mask[2:4, 2:4] = True                 # 4 px
    mask[10:15, 12:20] = True             # 40 px
    mask[15, 20] = True                   # diagonal neighbour: 8-connected, part of it
    assert R.mask_box(mask) == (12, 10, 9, 6)
    assert R.largest_component(mask).sum() == 41
    assert R.mask_box(np.zeros((5, 5), bool)) is None
    assert not R.largest_component(np.zeros((5, 5), bool)).any()


def test_cut_out_pads_with_zeros_not_border_pixels():
    img = np.arange(1, 21, dtype=np.float32).reshape(4, 5)     # no zero inside the photo
    crop = R.cut_out(img, (-2, -1, 4, 4))
    expected = np.array([[0, 0, 0, 0],
                         [0, 0, 1, 2],
                         [0, 0, 6, 7],
                         [0, 0, 11, 12]], np.float32)
    assert np.array_equal(crop, expected)
    rgb = np.ones((4, 5, 3), np.uint8)
    over = R.cut_out(rgb, (3, 2, 4, 3))                         # past the right and bottom
    assert over.shape == (3, 4, 3) and over.dtype == np.uint8
    assert over[:2, :2].all() and not over[2:].any() and not over[:, 2:].any()
    assert not R.cut_out(img, (10, 10, 3, 3)).any()             # no overlap at all


def test_paste_is_the_inverse_of_cut_out_inside_the_photo():
    rng = np.random.default_rng(0)
    img = rng.random((6, 7, 3)).astype(np.float32) + 1
    for box in ((-2, -1, 5, 5), (3, 2, 6, 6), (1, 1, 3, 3), (-3, -3, 14, 14)):
        back = R.paste(R.cut_out(img, box), box, 7, 6)
        x, y, w, h = box
        inside = np.zeros((6, 7), bool)
        inside[max(y, 0):y + h, max(x, 0):x + w] = True
        assert np.array_equal(back[inside], img[inside]) and not back[~inside].any()
    with pytest.raises(ValueError, match="3x3"):
        R.paste(np.zeros((3, 3)), (0, 0, 4, 4), 7, 6)


def test_parse_and_check_box_one_line_errors():
    assert R.parse_box("1,2,3,4") == (1, 2, 3, 4)
    for bad in ("1,2,3", "a,b,c,d", "1,2,0,4", "-1,2,3,4"):
        with pytest.raises(R.BoxError, match="--box"):
            R.parse_box(bad)
    with pytest.raises(R.BoxError, match="outside the 10x8 image"):
        R.check_inside((5, 5, 6, 2), 10, 8)
    with pytest.raises(R.BoxError, match="--no-refine"):
        R.resolve_refine(False, (1, 1, 2, 2))
    assert R.resolve_refine(None, (1, 1, 2, 2)) is None     # the model card's choice
    assert R.resolve_refine(True, None) and not R.resolve_refine(False, None)


# ---------------------------------------------------------------- the runtime
def _scene(rng, size=64):
    """A 64x64 test photo: a bright blob on a darker textured background."""
    img = rng.random((size, size, 3)).astype(np.float32) * 0.3
    cv2.circle(img, (size // 2, size // 2 + 4), size // 4, (0.9, 0.6, 0.2), -1)
    return img


def test_crop_pass_keeps_depth_scaled_and_pastes_back(tiny_models):
    from draco_cli.runtime import Model

    m = Model(str(tiny_models["full"]), threads=1)           # 64x64 input, focal 70
    small = _scene(np.random.default_rng(1))
    ref = m.predict([small], [70.0])[0]
    # The same view at twice the resolution (focal 140) inside a larger photo: the crop
    # around it is resized 128 -> 64, back to the small view, so its depth is the small
    # view's (the crop's scale 64/128 times focal 140 is focal 70 at the model's input).
    big = cv2.resize(small, (128, 128), interpolation=cv2.INTER_NEAREST)
    photo = np.zeros((200, 300, 3), np.float32)
    photo[40:168, 100:228] = big
    out = m.predict([photo], [140.0], boxes=[(100, 40, 128, 128)], margin=0.0, dy=0.0)[0]
    assert out["crop"] == (100, 40, 128, 128)
    for key in ("depth", "mask", "nocs"):
        assert out[key].shape[:2] == (200, 300)
    d = cv2.resize(out["depth"][40:168, 100:228], (64, 64), interpolation=cv2.INTER_AREA)
    assert np.median(d / ref["depth"]) == pytest.approx(1.0, abs=0.02)
    outside = np.ones((200, 300), bool)
    outside[40:168, 100:228] = False
    for key in ("depth", "mask", "nocs"):
        assert not out[key][outside].any(), key   # outside the crop: no object


def test_refine_crops_around_the_first_pass_mask(tiny_models):
    from draco_cli.runtime import Model

    m = Model(str(tiny_models["fg"]), threads=1)              # mask: foreground everywhere
    img = _scene(np.random.default_rng(2), 64)[:48]           # a 64x48 photo
    out = m.predict([img], refine=True, margin=0.25, dy=0.0)[0]
    # The first pass's mask is the whole photo: box (0, 0, 64, 48), side 64 * 1.5 = 96.
    assert out["crop"] == (-16, -24, 96, 96)
    assert (out["mask"] > 0.5).all() and out["mask"].shape == (48, 64)
    one = m.predict([img])[0]
    assert "crop" not in one


def test_refine_keeps_the_first_pass_when_its_mask_is_empty(tiny_models, monkeypatch):
    from draco_cli.runtime import Model

    m = Model(str(tiny_models["full"]), threads=1)
    img = _scene(np.random.default_rng(3))
    real = m._infer        # the network's model-size outputs, with an empty mask
    monkeypatch.setattr(m, "_infer", lambda inputs, batch: [
        {**r, "mask": np.zeros_like(r["mask"])} for r in real(inputs, batch)])
    out = m.predict([img], refine=True)[0]
    assert "crop" not in out and not out["mask"].any()


def test_card_test_time_refine_is_the_default_and_can_be_overridden(tiny_models):
    from draco_cli.runtime import Model

    img = _scene(np.random.default_rng(4), 64)[:48]
    m = Model(str(tiny_models["fg"]), threads=1)
    assert not m.refine and "crop" not in m.predict([img])[0]      # a card without it: off
    m.card.setdefault("test_time", {})["refine"] = True
    m.set_refine(None)
    assert m.refine
    assert m.predict([img], margin=0.25, dy=0.0)[0]["crop"] == (-16, -24, 96, 96)
    assert "crop" not in m.predict([img], refine=False)[0]         # --no-refine wins
    m.set_refine(False)
    assert "crop" not in m.predict([img])[0]


def test_export_records_refine_and_evaluate_follows_it(tiny_models, rendered, tmp_path,
                                                      capsys, monkeypatch):
    from clitools import model_copy, small_evaluate
    from draco_cli.runtime import Model

    model = model_copy(tiny_models["full"], tmp_path, "m")
    graph = model.read_bytes()
    code, _, err = run(["export", model, "-o", model, "--refine"], capsys)
    assert code == 0, err
    assert model.read_bytes() == graph
    assert json.loads(model.with_suffix(".json").read_text())["test_time"] == {"refine": True}
    assert Model(str(model)).refine is True
    code, _, err = run(["export", model, "-o", model, "--refine-min-zoom", "1.5"], capsys)
    assert code == 0, err
    card = json.loads(model.with_suffix(".json").read_text())
    assert card["test_time"] == {"refine": True} and card["refine"]["min_zoom"] == 1.5
    assert Model(str(model)).min_zoom == 1.5
    code, _, err = run(["export", model, "-o", model, "--refine-min-zoom", "-1"], capsys)
    assert code == 2 and "--refine-min-zoom" in err
    # evaluate predicts as the card says unless told otherwise
    seen = []
    real = Model.predict_iter

    def spy(self, images, focals=None, batch=8, refine=None, *rest, **kw):
        seen.append(self.refine if refine is None else refine)
        return real(self, images, focals, batch, refine, *rest, **kw)
    monkeypatch.setattr(Model, "predict_iter", spy)
    for flags, want in (((), True), (("--no-refine",), False)):
        seen.clear()
        small_evaluate(model, rendered["car"], tmp_path / f"r{len(flags)}", *flags)
        assert seen and set(seen) == {want}
        report = json.loads((tmp_path / f"r{len(flags)}" / "metrics.json").read_text())
        assert report["refine"]["model"] is want


def test_min_zoom_keeps_the_first_pass_of_an_object_already_framed(tiny_models):
    from draco_cli.runtime import Model

    m = Model(str(tiny_models["fg"]), threads=1)              # mask: foreground everywhere
    img = _scene(np.random.default_rng(2), 64)[:48]
    assert m.min_zoom == R.MIN_ZOOM == 0.0
    m.card.setdefault("test_time", {})["refine"] = True
    m.set_refine(None)                                        # the card's choice: on
    # The whole-photo box gives a 96-pixel crop of a 64-pixel photo: zoom 2/3.
    for zoom, crops in ((0.6, True), (0.7, False)):
        m.card["refine"] = {"min_zoom": zoom}
        out = m.predict([img], margin=0.25, dy=0.0)[0]
        assert ("crop" in out) is crops, zoom
    # --refine asked for crops every object found: in predict, or in the Model
    assert "crop" in m.predict([img], refine=True, margin=0.25, dy=0.0)[0]
    m.set_refine(True)
    assert "crop" in m.predict([img], margin=0.25, dy=0.0)[0]
    # a box the user gives is always cropped to
    out = m.predict([img], boxes=[(0, 0, 64, 48)], margin=0.25, dy=0.0)[0]
    assert out["crop"] == (-16, -24, 96, 96)


def test_card_overrides_the_framing(tiny_models):
    from draco_cli.runtime import Model

    m = Model(str(tiny_models["full"]), threads=1)
    assert (m.margin, m.dy) == (R.MARGIN["car"], R.DY["car"])   # the tiny card says car
    m.card["refine"] = {"margin": 0.3, "dy": 0.0}
    assert (m.margin, m.dy) == (0.3, 0.0)


# ---------------------------------------------------------------- the CLI
def _shipped_car():
    from draco_cli.runtime import shipped_models

    if "car" not in shipped_models():
        pytest.skip("no shipped car model in this checkout")


def test_cli_box_and_no_refine_on_the_example(tmp_path, capsys):
    _shipped_car()
    code, out, err = run(["predict", EXAMPLE, "--out", tmp_path / "a.nocs.png", "--mask",
                          tmp_path / "a.mask.png", "--box", "7,48,98,38", "--json", "-q"], capsys)
    assert code == 0, err
    rec = json.loads(out)[0]
    assert rec["crop"] == [-10, -7, 131, 131]          # 98 * 1.34 = 131, box 8 px low
    mask = cv2.imread(str(tmp_path / "a.mask.png"), cv2.IMREAD_UNCHANGED) > 0
    assert mask.shape == (128, 128) and 1500 < mask.sum() < 4000
    code, out, err = run(["predict", EXAMPLE, "--out", tmp_path / "b.nocs.png", "--no-refine",
                          "--json", "-q"], capsys)
    assert code == 0, err
    assert json.loads(out)[0]["crop"] is None
    code, out, err = run(["pose", EXAMPLE, "-K", "draco-synth-128", "--box", "7,48,98,38",
                          "--json"], capsys)
    assert code == 0, err
    assert json.loads(out)["crop"] == [-10, -7, 131, 131]
    code, out, err = run(["fuse", EXAMPLE, "-o", tmp_path / "f.ply", "--refine", "--json",
                          "-q"], capsys)
    assert code == 0, err
    assert json.loads(out)["points_in"] > 1000


@pytest.mark.parametrize("command,extra", [("predict", ["--out", "X.nocs.png"]),
                                           ("pose", ["-K", "draco-synth-128"]),
                                           ("fuse", ["-o", "X.ply"])])
def test_cli_box_errors_are_one_line(command, extra, tmp_path, capsys):
    _shipped_car()
    extra = [str(tmp_path / e) if e.startswith("X.") else e for e in extra]
    code, _, err = run([command, EXAMPLE, *extra, "--box", "7,48,98,38", "--no-refine"], capsys)
    assert code == 2 and "--no-refine" in err and len(err.strip().splitlines()) == 1
    code, _, err = run([command, EXAMPLE, *extra, "--box", "7,48"], capsys)
    assert code == 2 and "expected x,y,w,h" in err and len(err.strip().splitlines()) == 1
    code, _, err = run([command, EXAMPLE, *extra, "--box", "100,100,50,50"], capsys)
    assert code != 0 and "lies outside the 128x128 image" in err
