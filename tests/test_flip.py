"""Averaging with the mirror image (Model(flip=...), --flip, the card's test_time.flip)."""
from __future__ import annotations

import json
import shutil

import cv2
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

pytest.importorskip("onnxruntime")

from draco_cli.runtime import Model, ModelError, mirror_average  # noqa: E402
from clitools import one_line, run  # noqa: E402


def _maps(rng, n=2, h=5, w=7):
    return (rng.uniform(0.5, 3, (n, 1, h, w)).astype(np.float32),
            rng.uniform(0, 1, (n, 1, h, w)).astype(np.float32),
            rng.uniform(0, 1, (n, 3, h, w)).astype(np.float32))


def _mirror(depth, mask, nocs):
    """What a network that respects the object's symmetry gives for the mirror image."""
    m_nocs = nocs[..., ::-1].copy()
    m_nocs[:, 0] = 1 - m_nocs[:, 0]
    return depth[..., ::-1], mask[..., ::-1], m_nocs


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000))
def test_a_symmetric_answer_is_its_own_average(seed):
    maps = _maps(np.random.default_rng(seed))
    for a, b in zip(maps, mirror_average(*maps, *_mirror(*maps))):
        np.testing.assert_allclose(b, a, atol=1e-6)


def test_nocs_comes_from_the_pass_that_sees_the_object():
    depth, mask, nocs = _maps(np.random.default_rng(1))
    m_depth, m_mask, m_nocs = _maps(np.random.default_rng(2))
    m_mask[:] = 0.0                       # the mirror pass sees nothing
    d, m, n = mirror_average(depth, mask, nocs, m_depth, m_mask, m_nocs)
    np.testing.assert_allclose(n, nocs, atol=1e-6)
    np.testing.assert_allclose(m, mask / 2, atol=1e-7)
    np.testing.assert_allclose(d, (depth + m_depth[..., ::-1]) / 2, atol=1e-6)


def _with_frame(tiny_models, tmp_path, **card_fields):
    """The tiny full model, its card saying the documented frame is folded in."""
    copy = tmp_path / "framed.onnx"
    shutil.copy(tiny_models["full"], copy)
    card = json.loads(tiny_models["full"].with_suffix(".json").read_text())
    card["file"] = copy.name
    card["outputs"]["nocs"]["frame"] = {"fitted_on": "a test"}
    card.update(card_fields)
    copy.with_suffix(".json").write_text(json.dumps(card))
    return copy


def test_model_flip_runs_the_mirror_and_the_card_decides(tiny_models, tmp_path):
    framed = _with_frame(tiny_models, tmp_path)
    x = np.random.default_rng(0).uniform(0, 1, (40, 56, 3)).astype(np.float32)
    plain = Model(str(framed)).predict([x])[0]
    flipped = Model(str(framed), flip=True).predict([x])[0]
    mirrored = Model(str(framed)).predict([x[:, ::-1]])[0]
    by_hand = mirror_average(*(a[None, None] for a in (plain.depth, plain.mask)),
                             plain.nocs.transpose(2, 0, 1)[None],
                             *(a[None, None] for a in (mirrored.depth, mirrored.mask)),
                             mirrored.nocs.transpose(2, 0, 1)[None])
    np.testing.assert_allclose(flipped.mask, by_hand[1][0, 0], atol=1e-5)
    np.testing.assert_allclose(flipped.depth, by_hand[0][0, 0], atol=1e-5)
    assert not Model(str(framed)).flip
    default_on = _with_frame(tiny_models, tmp_path, test_time={"flip": True})
    assert Model(str(default_on)).flip and not Model(str(default_on), flip=False).flip


def test_flip_needs_the_documented_frame(tiny_models, tmp_path, capsys):
    with pytest.raises(ModelError, match="documented NOCS frame"):
        Model(str(tiny_models["full"]), flip=True)
    photo = tmp_path / "p.png"
    cv2.imwrite(str(photo), np.full((40, 56, 3), 90, np.uint8))
    code, _, err = run(["predict", photo, "--out", tmp_path / "n.png", "--model",
                        tiny_models["full"], "--flip"], capsys)
    assert code == 2 and not (tmp_path / "n.png").exists()
    one_line(err, "documented NOCS frame")
    code, _, err = run(["export", tiny_models["full"], "-o", tmp_path / "x.onnx", "--flip"],
                       capsys)
    assert code == 2
    one_line(err, "documented NOCS frame")
    assert not (tmp_path / "x.onnx").exists()


def test_export_changes_only_the_card(tiny_models, tmp_path, capsys):
    framed = _with_frame(tiny_models, tmp_path)
    graph = framed.read_bytes()
    code, out, err = run(["export", framed, "-o", framed, "--flip"], capsys)
    assert code == 0, err
    assert framed.read_bytes() == graph
    assert json.loads(framed.with_suffix(".json").read_text())["test_time"] == {"flip": True}
    assert Model(str(framed)).flip
    other = tmp_path / "other.onnx"
    code, out, err = run(["export", framed, "-o", other, "--no-flip", "--ransac-threshold",
                          "0.05"], capsys)
    assert code == 0, err
    card = json.loads(other.with_suffix(".json").read_text())
    assert other.read_bytes() == graph and card["file"] == "other.onnx"
    assert card["test_time"] == {"flip": False} and card["pose"]["ransac_threshold"] == 0.05
    code, _, err = run(["export", framed, "-o", tmp_path / "third.onnx"], capsys)
    assert code == 2 and not (tmp_path / "third.onnx").exists()
    one_line(err, "--int8")
