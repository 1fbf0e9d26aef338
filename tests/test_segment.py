"""Snapping the mask to the photo (draco_cli.segment, Model(grabcut=...), --grabcut)."""
from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from draco_cli.refine import largest_component
from draco_cli.segment import (DEFAULT_BAND, MIN_SEEDS, SIDE, filled, grabcut_foreground,
                               trimap, window_box, working_side)


def _iou(a, b):
    return (a & b).sum() / (a | b).sum()


def _scene(seed: int, h: int = 120, w: int = 160):
    """A textured photo with an ellipse of another colour, and the ellipse's mask."""
    rng = np.random.default_rng(seed)
    img = np.empty((h, w, 3), np.float32)
    img[:] = rng.uniform(0.5, 1.0, 3)
    img += rng.normal(0, 0.03, img.shape).astype(np.float32)
    truth = np.zeros((h, w), np.uint8)
    centre = (int(rng.integers(60, 100)), int(rng.integers(45, 75)))
    axes = (int(rng.integers(25, 45)), int(rng.integers(15, 30)))
    cv2.ellipse(truth, centre, axes, float(rng.uniform(0, 180)), 0, 360, 1, -1)
    obj = rng.uniform(0.0, 0.4, 3).astype(np.float32)
    img[truth > 0] = obj + rng.normal(0, 0.03, ((truth > 0).sum(), 3)).astype(np.float32)
    return np.clip(img, 0, 1), truth > 0


def _coarse(truth: np.ndarray, seed: int) -> np.ndarray:
    """A network-like probability map: the object blurred, shrunk and shifted a little,
    with a false blob elsewhere (the habits the cut should remove)."""
    rng = np.random.default_rng(seed)
    m = cv2.erode(truth.astype(np.uint8), np.ones((7, 7), np.uint8))
    m = np.roll(m, (int(rng.integers(-3, 4)), int(rng.integers(-3, 4))), (0, 1))
    p = cv2.GaussianBlur(m.astype(np.float32), (0, 0), 4)
    p[5:20, 5:15] = np.maximum(p[5:20, 5:15], 0.6)
    return np.clip(p * 1.2, 0, 1)


@settings(max_examples=12, deadline=None)
@given(st.integers(0, 10_000))
def test_the_cut_follows_the_photo_better_than_the_coarse_mask(seed):
    img, truth = _scene(seed)
    prob = _coarse(truth, seed)
    before = _iou(prob > 0.5, truth)
    after = _iou(grabcut_foreground(img, prob), truth)
    assert after > 0.85 and after > before + 0.1


def test_same_input_same_answer_and_uint8_is_the_same_photo():
    img, truth = _scene(3)
    prob = _coarse(truth, 3)
    a = grabcut_foreground(img, prob)
    b = grabcut_foreground(img, prob)
    c = grabcut_foreground((img * 255 + 0.5).astype(np.uint8), prob)
    assert a.dtype == bool and a.shape == truth.shape
    assert np.array_equal(a, b) and np.array_equal(a, c)


def test_too_few_seeds_keep_the_network_foreground():
    img, truth = _scene(4)
    assert not grabcut_foreground(img, np.zeros(truth.shape, np.float32)).any()
    assert grabcut_foreground(img, np.ones(truth.shape, np.float32)).all()
    tiny = np.zeros(truth.shape, np.float32)
    tiny[60, 80] = 1.0                       # one pixel: under MIN_SEEDS at any scale
    assert np.array_equal(grabcut_foreground(img, tiny), tiny > 0.5)
    assert MIN_SEEDS > 1


@settings(max_examples=8, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([1.0, 0.5, 0.25]))   # exact in binary
def test_relative_band_reads_the_photo_s_own_confidence(seed, top):
    """relative: a map scaled down (a network unsure everywhere) cuts as the confident
    map does."""
    img, truth = _scene(seed)
    prob = _coarse(truth, seed)
    prob = prob / prob.max()
    confident = grabcut_foreground(img, prob)
    assert np.array_equal(grabcut_foreground(img, prob * top, relative=True), confident)
    assert np.array_equal(grabcut_foreground(img, prob, relative=True), confident)


def _large_scene(seed: int, zoom: int = 5):
    """_scene at zoom times its size, its edges as sharp as at 1x (nearest-neighbour
    upsampling) and fresh noise per pixel: a photo with detail past SIDE."""
    img, truth = _scene(seed)
    h, w = truth.shape
    big = cv2.resize(img, (w * zoom, h * zoom), interpolation=cv2.INTER_NEAREST)
    big += np.random.default_rng(seed).normal(0, 0.03, big.shape).astype(np.float32)
    truth = cv2.resize(truth.astype(np.uint8), (w * zoom, h * zoom),
                       interpolation=cv2.INTER_NEAREST) > 0
    prob = cv2.resize(_coarse(truth[::zoom, ::zoom], seed), (w * zoom, h * zoom))
    return np.clip(big, 0, 1), truth, prob


def test_working_side_known_answers():
    assert working_side(5000) == working_side(100) == SIDE
    assert working_side(5000, max_side=768) == 768
    assert working_side(600, max_side=768) == 600
    assert working_side(128, max_side=768) == SIDE     # small photos are cut as before
    assert working_side(600, side=192, max_side=400) == 400


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 10_000), st.integers(SIDE, 4000))
def test_working_side_lies_between_side_and_max_side(longer, top):
    side = working_side(longer, max_side=top)
    assert SIDE <= side <= top
    assert side == min(max(longer, SIDE), top)


def test_a_photo_under_side_is_cut_as_before_whatever_max_side():
    img, truth = _scene(7)                   # 160 px: under SIDE
    prob = _coarse(truth, 7)
    assert np.array_equal(grabcut_foreground(img, prob, max_side=2000),
                          grabcut_foreground(img, prob))


@pytest.mark.parametrize("seed", [0, 3, 4, 7])      # fixed: gains of 0.007 to 0.04
def test_a_large_photo_cut_at_its_own_size_follows_its_edges_closer(seed):
    img, truth, prob = _large_scene(seed)      # 800 px
    coarse = _iou(grabcut_foreground(img, prob), truth)
    fine = _iou(grabcut_foreground(img, prob, max_side=800), truth)
    assert fine > coarse + 0.005 and fine > 0.95


def test_a_large_window_only_windows_photos_cut_above_side():
    small, truth = _scene(8)
    prob = _coarse(truth, 8)
    assert np.array_equal(grabcut_foreground(small, prob, window="large", max_side=800),
                          grabcut_foreground(small, prob))
    img, _, prob = _large_scene(8)
    assert np.array_equal(grabcut_foreground(img, prob, window="large", max_side=800),
                          grabcut_foreground(img, prob, window=True, max_side=800))
    assert np.array_equal(grabcut_foreground(img, prob, window="large"),
                          grabcut_foreground(img, prob))


def test_trimap_labels_by_band():
    prob = np.array([[0.02, 0.3, 0.6, 0.95]])
    assert trimap(prob, 0.1, 0.9).tolist() == [[cv2.GC_BGD, cv2.GC_PR_BGD, cv2.GC_PR_FGD,
                                                 cv2.GC_FGD]]


def test_pose_pixels_are_the_network_s_own_snapped_or_not():
    from draco_cli.maps import Maps

    rng = np.random.default_rng(0)
    prob = rng.uniform(0, 1, (6, 8)).astype(np.float32)
    snapped = rng.uniform(0, 1, (6, 8)) > 0.5
    plain = Maps(np.ones((6, 8)), prob, np.zeros((6, 8, 3)))
    assert np.array_equal(plain.pose_pixels, prob > 0.5)
    assert np.array_equal(plain.foreground, prob > 0.5)
    snap = Maps(np.ones((6, 8)), prob, np.zeros((6, 8, 3)), snapped=snapped)
    assert np.array_equal(snap.foreground, snapped)
    assert np.array_equal(snap.pose_pixels, prob > 0.5)


pytest.importorskip("onnxruntime")

from draco_cli.runtime import Model  # noqa: E402
from clitools import model_copy, small_evaluate  # noqa: E402


def test_model_snaps_its_masks_as_the_card_or_the_caller_says(tiny_models, tmp_path):
    img, _ = _scene(5, 64, 64)
    plain = model_copy(tiny_models["full"], tmp_path, "plain")
    band = {"sure_bg": 0.2, "sure_fg": 0.8}
    on = model_copy(tiny_models["full"], tmp_path, "on", test_time={"grabcut": band})
    assert Model(str(plain)).grabcut is None and Model(str(on)).grabcut == band
    assert Model(str(on), grabcut=False).grabcut is None
    assert Model(str(plain), grabcut=True).grabcut == DEFAULT_BAND
    m = Model(str(on)).predict([img])[0]
    assert np.array_equal(m.snapped, grabcut_foreground(img, m.mask, **band))
    assert np.array_equal(m.foreground, m.snapped)
    assert Model(str(plain)).predict([img])[0].snapped is None


def test_the_card_s_max_side_reaches_the_cut(tiny_models, tmp_path):
    img, _, _ = _large_scene(5, zoom=3)        # 480 px
    band = {"sure_bg": 0.2, "sure_fg": 0.8, "max_side": 480}
    m = Model(str(model_copy(tiny_models["full"], tmp_path, "on",
                             test_time={"grabcut": band}))).predict([img])[0]
    assert np.array_equal(m.snapped, grabcut_foreground(img, m.mask, **band))
    # and that is not the 256-px cut, so a card whose max_side were dropped would fail
    assert not np.array_equal(m.snapped, grabcut_foreground(img, m.mask, 0.2, 0.8))
    large = {**band, "large": {"sure_bg": 0.4, "sure_fg": 0.55, "iterations": 1}}
    m2 = Model(str(model_copy(tiny_models["full"], tmp_path, "large",
                              test_time={"grabcut": large}))).predict([img])[0]
    assert np.array_equal(m2.snapped, grabcut_foreground(img, m2.mask, **large))
    assert not np.array_equal(m2.snapped, m.snapped)     # the large settings reached it


@given(st.integers(0, 2**31 - 1))
@settings(max_examples=40, deadline=None)
def test_window_box_holds_the_free_pixels_inside_the_image(seed):
    rng = np.random.default_rng(seed)
    h, w = (int(v) for v in rng.integers(8, 60, 2))
    free = rng.uniform(size=(h, w)) < rng.uniform(0, 0.05)
    y0, y1, x0, x1 = window_box(free)
    assert 0 <= y0 < y1 <= h and 0 <= x0 < x1 <= w
    assert free.sum() == free[y0:y1, x0:x1].sum()


def test_window_box_known_answer_and_the_windowed_cut():
    free = np.zeros((100, 200), bool)
    free[40:60, 50:90] = True                  # a 20 x 40 box: pad 0.15 * 40 + 4 = 10
    assert window_box(free) == (30, 70, 40, 100)
    assert window_box(np.zeros((5, 6), bool)) == (0, 5, 0, 6)
    img, truth = _scene(3)
    prob = _coarse(truth, 3)
    cut = grabcut_foreground(img, prob, window=True)
    assert _iou(cut, truth) > 0.9 > _iou(prob > 0.5, truth)
    assert np.array_equal(cut, grabcut_foreground(img, prob, window=True))


def test_filled_known_answer():
    m = np.zeros((7, 8), bool)
    m[1:6, 1:6] = True
    m[3, 3] = False                             # a hole: filled
    m[2, 5] = False                             # a notch open to the outside: kept open
    m[1:3, 7] = True                            # another piece, at the border
    out = filled(m)
    assert out[3, 3] and not out[2, 5] and (out ^ m).sum() == 1
    m[4, 3] = m[4, 4] = False                   # joined to the first (4-connected): one hole
    assert filled(m)[3:5, 3].all() and filled(m)[4, 4]
    assert not filled(np.zeros((4, 4), bool)).any() and filled(np.ones((4, 4), bool)).all()


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.3, 0.7))
def test_filled_keeps_the_mask_and_leaves_only_the_outside(seed, density):
    m = np.random.default_rng(seed).random((12, 15)) < density
    out = filled(m)
    assert not (m & ~out).any()
    assert np.array_equal(filled(out), out)
    # every background piece left touches the border (4-connected, as filled reads it)
    n, pieces = cv2.connectedComponents((~out).astype(np.uint8), connectivity=4)
    rim = set(np.concatenate([pieces[0], pieces[-1], pieces[:, 0], pieces[:, -1]])[
        np.concatenate([~out[0], ~out[-1], ~out[:, 0], ~out[:, -1]])])
    assert rim == set(range(1, n))


def test_large_settings_reach_only_photos_cut_above_side():
    small, truth = _scene(9)
    prob = _coarse(truth, 9)
    large = {"sure_bg": 0.3, "sure_fg": 0.6, "iterations": 1}
    assert np.array_equal(grabcut_foreground(small, prob, large=large, fill_holes="large",
                                             max_side=800), grabcut_foreground(small, prob))
    img, truth, prob = _large_scene(9)
    ys, xs = np.nonzero(truth)                  # a window of background colour inside it
    cy, cx = int(ys.mean()), int(xs.mean())
    img[cy - 12:cy + 12, cx - 12:cx + 12] = img[2, 2]
    prob[cy - 12:cy + 12, cx - 12:cx + 12] = 0.3     # the network unsure there
    plain = grabcut_foreground(img, prob, max_side=800)
    assert (filled(plain) & ~plain).any()       # the cut has a hole
    other = grabcut_foreground(img, prob, 0.3, 0.6, iterations=1, max_side=800)
    assert not np.array_equal(plain, other)     # so the comparisons below can fail
    assert np.array_equal(grabcut_foreground(img, prob, large=large, max_side=800), other)
    assert np.array_equal(grabcut_foreground(img, prob, large=large), grabcut_foreground(
        img, prob))                             # cut at 256: the large settings stay out
    assert np.array_equal(grabcut_foreground(img, prob, fill_holes="large", max_side=800),
                          filled(plain))


def test_largest_component_known_answer():
    m = np.zeros((6, 9), bool)
    m[0:2, 0:2] = True                          # 4 pixels
    m[3:6, 4:7] = True                          # 9 pixels
    m[2, 7] = True                              # touches the 9 diagonally: 8-connected
    keep = largest_component(m)
    assert keep.sum() == 10 and not keep[0:2, 0:2].any() and keep[2, 7]
    assert np.array_equal(largest_component(keep), keep)
    assert not largest_component(np.zeros((3, 3), bool)).any()


@settings(max_examples=8, deadline=None)
@given(st.integers(0, 10_000))
def test_the_largest_piece_of_the_cut_is_one_piece_of_it(seed):
    img, truth = _scene(seed)
    prob = _coarse(truth, seed)
    cut = grabcut_foreground(img, prob)
    one = largest_component(cut)
    assert not (one & ~cut).any()
    assert cv2.connectedComponents(one.astype(np.uint8), connectivity=8)[0] == 2
    assert _iou(one, truth) >= _iou(cut, truth) - 0.01


def test_a_single_photo_is_loaded_once(tiny_models, tmp_path):
    """First pass, crop and snap reuse the loaded photo; batches still match arrays."""
    img, _ = _scene(6, 64, 80)
    other, _ = _scene(7, 64, 80)
    model = Model(str(model_copy(tiny_models["full"], tmp_path, "m")), grabcut=True)
    calls = []

    def photo(image):
        def load():
            calls.append(1)
            return image.copy()
        return load
    for refine in (False, True):
        calls.clear()
        got = model.predict([photo(img)], refine=refine, boxes=[(5, 5, 40, 30)])[0]
        want = model.predict([img], refine=refine, boxes=[(5, 5, 40, 30)])[0]
        assert len(calls) == 1
        assert np.array_equal(got.snapped, want.snapped) and np.array_equal(got.nocs, want.nocs)
    got = model.predict([photo(img), photo(other)], refine=True)
    want = model.predict([img, other], refine=True)
    for g, w in zip(got, want):
        assert np.array_equal(g.snapped, w.snapped) and np.array_equal(g.depth, w.depth)


def test_evaluate_snaps_the_model_s_masks(tiny_models, rendered, tmp_path, monkeypatch):
    import draco_cli.segment as segment

    calls = []

    def spy(image, prob, **band):
        calls.append(band)
        return prob > 0.5
    monkeypatch.setattr(segment, "grabcut_foreground", spy)
    small_evaluate(tiny_models["fg"], rendered["car"], tmp_path / "off")
    assert not calls
    small_evaluate(tiny_models["fg"], rendered["car"], tmp_path / "on", "--grabcut")
    assert calls == [DEFAULT_BAND] * len(calls) and len(calls) > 0


def test_evaluate_pose_keeps_the_network_s_pixels(tiny_models, rendered, tmp_path,
                                                  monkeypatch):
    """A snap that empties every mask leaves nothing to score for NOCS, but pose, which
    uses the network's own pixels, is measured as without the snap."""
    import draco_cli.segment as segment

    monkeypatch.setattr(segment, "grabcut_foreground", lambda image, prob, **band:
                        np.zeros(prob.shape, bool))
    on, off = (small_evaluate(tiny_models["fg"], rendered["car"], tmp_path / flag, flag)
               for flag in ("--grabcut", "--no-grabcut"))
    assert on["views"] == 0 < off["views"] and on["chamfer_recon"] is None
    assert on["pose_map"] == off["pose_map"]
    assert on["rotation_error_median_deg"] == off["rotation_error_median_deg"] < 180


def test_export_records_the_band_in_the_card(tiny_models, tmp_path, capsys):
    from clitools import one_line, run

    model = model_copy(tiny_models["full"], tmp_path, "m")
    graph = model.read_bytes()
    code, _, err = run(["export", model, "-o", model, "--grabcut", "0.05,0.95"], capsys)
    assert code == 0, err
    assert model.read_bytes() == graph
    card = json.loads(model.with_suffix(".json").read_text())
    assert card["test_time"] == {"grabcut": {"sure_bg": 0.05, "sure_fg": 0.95}}
    assert Model(str(model)).grabcut == {"sure_bg": 0.05, "sure_fg": 0.95}
    code, _, err = run(["export", model, "-o", model, "--grabcut", "0.01,0.99,relative"],
                       capsys)
    assert code == 0, err
    assert Model(str(model)).grabcut == {"sure_bg": 0.01, "sure_fg": 0.99, "relative": True}
    code, _, err = run(["export", model, "-o", model, "--grabcut",
                        "0.1,0.9,relative,max_side=768"], capsys)
    assert code == 0, err
    assert Model(str(model)).grabcut == {"sure_bg": 0.1, "sure_fg": 0.9, "relative": True,
                                         "max_side": 768}
    code, _, err = run(["export", model, "-o", model, "--grabcut",
                        "0.1,0.9,max_side=512,window=large"], capsys)
    assert code == 0, err
    assert Model(str(model)).grabcut == {"sure_bg": 0.1, "sure_fg": 0.9, "max_side": 512,
                                         "window": "large"}
    code, _, err = run(["export", model, "-o", model, "--grabcut",
                        "0.1,0.9,large_rounds=2,fill=large,large_band=0.05/0.95"], capsys)
    assert code == 0, err
    assert Model(str(model)).grabcut == {"sure_bg": 0.1, "sure_fg": 0.9, "fill_holes": "large",
                                         "large": {"sure_bg": 0.05, "sure_fg": 0.95,
                                                   "iterations": 2}}
    code, _, err = run(["export", model, "-o", model, "--grabcut", "0.1,0.9,fill"], capsys)
    assert code == 0, err
    assert Model(str(model)).grabcut["fill_holes"] is True
    code, _, err = run(["export", model, "-o", model, "--grabcut", "off"], capsys)
    assert code == 0, err
    assert Model(str(model)).grabcut is None
    for bad in ("0.6,0.9", "0.1", "a,b", "0.1,0.9,absolute", "0.1,0.9,relative,x",
                "0.1,0.9,max_side=100", "0.1,0.9,max_side=x", "0.1,0.9,relative,relative",
                "0.1,max_side=512", "0.1,0.9,window=1", "0.1,0.9,max_side", "",
                "0.1,0.9,relative=large", "0.1,0.9,fill=x", "0.1,0.9,fill,fill=large",
                "0.1,0.9,large_band=0.6/0.9", "0.1,0.9,large_band=0.05",
                "0.1,0.9,large_band=0.05/0.95/0.99", "0.1,0.9,large_rounds=0",
                "0.1,0.9,large_rounds=2,large_rounds=3", "0.1,0.9,large=0.05/0.95"):
        code, _, err = run(["export", model, "-o", tmp_path / "x.onnx", "--grabcut", bad],
                           capsys)
        assert code == 2 and not (tmp_path / "x.onnx").exists()
        one_line(err, "--grabcut")


def test_predict_writes_the_snapped_mask(tiny_models, tmp_path, capsys):
    from clitools import run
    from draco_cli.files import read_mask, read_photo

    img, _ = _scene(6, 64, 80)
    photo = tmp_path / "p.png"
    cv2.imwrite(str(photo), cv2.cvtColor((img * 255 + 0.5).astype(np.uint8), cv2.COLOR_RGB2BGR))
    model = model_copy(tiny_models["full"], tmp_path, "m")
    masks = {}
    for flag in ("--grabcut", "--no-grabcut"):
        out = tmp_path / f"n{flag}.png"
        code, _, err = run(["predict", photo, "--out", out, "--mask", tmp_path / f"m{flag}.png",
                            "--model", model, flag], capsys)
        assert code == 0, err
        masks[flag] = read_mask(tmp_path / f"m{flag}.png")
    prob = Model(str(model)).predict([read_photo(photo)])[0].mask
    assert np.array_equal(masks["--no-grabcut"], prob > 0.5)
    assert np.array_equal(masks["--grabcut"], grabcut_foreground(read_photo(photo), prob))


BAD_SECTIONS = (
    True, [0.1, 0.9], {"sure_bg": 0.1}, {"sure_bg": 0.6, "sure_fg": 0.9},
    {"sure_bg": "0.1", "sure_fg": 0.9}, {"sure_bg": 0.1, "sure_fg": 0.9, "side": 300},
    {"sure_bg": 0.1, "sure_fg": 0.9, "relative": "large"},
    {"sure_bg": 0.1, "sure_fg": 0.9, "window": "small"},
    {"sure_bg": 0.1, "sure_fg": 0.9, "fill_holes": 1},
    {"sure_bg": 0.1, "sure_fg": 0.9, "max_side": 100},
    {"sure_bg": 0.1, "sure_fg": 0.9, "max_side": 512.0},
    {"sure_bg": 0.1, "sure_fg": 0.9, "iterations": 0},
    {"sure_bg": 0.1, "sure_fg": 0.9, "large": 0.05},
    {"sure_bg": 0.1, "sure_fg": 0.9, "large": {"window": True}},
    {"sure_bg": 0.1, "sure_fg": 0.9, "large": {"sure_bg": 0.7}},
    {"sure_bg": 0.1, "sure_fg": 0.9, "large": {"iterations": True}},
)


def test_a_card_s_grabcut_section_is_checked_on_load(tiny_models, tmp_path, capsys):
    from clitools import one_line, run
    from draco_cli.runtime import ModelError

    good = {"sure_bg": 0.1, "sure_fg": 0.9, "relative": True, "window": "large",
            "max_side": 768, "fill_holes": "large", "iterations": 2,
            "large": {"sure_bg": 0.05, "sure_fg": 0.95, "iterations": 1}}
    for k, section in enumerate((good, False, {"sure_bg": 0.0, "sure_fg": 1.0})):
        model = model_copy(tiny_models["full"], tmp_path, f"good{k}",
                           test_time={"grabcut": section})
        net = Model(str(model))
        assert net.grabcut == (section or None)
        assert net.predict([np.full((300, 320, 3), 0.5, np.float32)])[0].mask.shape == (300, 320)
    for k, section in enumerate(BAD_SECTIONS):
        model = model_copy(tiny_models["full"], tmp_path, f"bad{k}",
                           test_time={"grabcut": section})
        with pytest.raises(ModelError, match="test_time.grabcut"):
            Model(str(model))
    img = tmp_path / "in.png"
    cv2.imwrite(str(img), np.full((32, 32, 3), 128, np.uint8))
    code, _, err = run(["predict", img, "--model", model, "--out", tmp_path / "o.png"], capsys)
    assert code == 2 and not (tmp_path / "o.png").exists()
    one_line(err, "test_time.grabcut.large")
