"""File formats: NOCS, depth, masks, atomic writes."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from draco_cli import files


@settings(max_examples=30, deadline=None)
@given(arrays(np.float32, (5, 7, 3), elements=st.floats(0, 1, width=32)))
def test_nocs_16bit_round_trip(tmp_path_factory, nocs):
    path = tmp_path_factory.mktemp("n") / "n.png"
    mask = np.ones((5, 7), bool)
    mask[0, 0] = False
    files.write_png(path, files.encode_nocs(nocs, mask))
    back = files.read_nocs(path)
    assert np.abs(back[mask] - nocs[mask]).max() <= 0.5 / 65535 + 1e-7
    assert (back[0, 0] == 0).all()


def test_nocs_bit_depth_detected_from_file(tmp_path):
    nocs = np.full((4, 4, 3), 0.5, np.float32)
    files.write_png(tmp_path / "a.png", files.encode_nocs(nocs, bits=8))
    files.write_png(tmp_path / "b.png", files.encode_nocs(nocs, bits=16))
    assert np.allclose(files.read_nocs(tmp_path / "a.png"), 128 / 255)
    assert np.allclose(files.read_nocs(tmp_path / "b.png"), 32768 / 65535)


def test_nocs_channel_order_is_rgb(tmp_path):
    nocs = np.zeros((2, 2, 3), np.float32)
    nocs[..., 0] = 1.0  # x -> red
    files.write_png(tmp_path / "x.png", files.encode_nocs(nocs, bits=8))
    import cv2
    bgr = cv2.imread(str(tmp_path / "x.png"))
    assert bgr[0, 0].tolist() == [0, 0, 255]


def test_depth_round_trip_and_range(tmp_path):
    depth = np.array([[0.0, 1.2345], [6.5, np.nan]], np.float32)
    files.write_png(tmp_path / "d.png", files.encode_depth(depth, 1e-4))
    back = files.read_depth(tmp_path / "d.png", 1e-4)
    assert np.allclose(back, [[0, 1.2345], [6.5, 0]], atol=5e-5)
    with pytest.raises(ValueError, match="16-bit range"):
        files.encode_depth(np.array([[7.0]]), 1e-4)
    with pytest.raises(files.DracoIOError, match="depth_scale"):
        files.read_depth(tmp_path / "d.png")
    np.save(tmp_path / "d.npy", depth)
    assert np.array_equal(files.read_depth(tmp_path / "d.npy"), depth, equal_nan=True)


def test_mask_round_trip(tmp_path):
    mask = np.random.default_rng(0).random((9, 11)) > 0.5
    files.write_png(tmp_path / "m.png", files.encode_mask(mask))
    assert np.array_equal(files.read_mask(tmp_path / "m.png"), mask)


def test_read_errors_name_the_file(tmp_path):
    (tmp_path / "empty.png").write_bytes(b"")
    (tmp_path / "text.png").write_text("hello")
    with pytest.raises(files.DracoIOError, match=r"empty.png: file is empty"):
        files.read_image(tmp_path / "empty.png")
    with pytest.raises(files.DracoIOError, match=r"text.png: not a readable image"):
        files.read_image(tmp_path / "text.png")
    with pytest.raises(files.DracoIOError, match=r"nope.png: file not found"):
        files.read_image(tmp_path / "nope.png")
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(files.DracoIOError, match=r"bad.json: not valid JSON"):
        files.read_json(tmp_path / "bad.json")


def test_atomic_write_leaves_nothing_on_failure(tmp_path, monkeypatch):
    target = tmp_path / "out.png"
    target.write_bytes(b"old")

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(files.os, "replace", boom)
    with pytest.raises(OSError):
        files.atomic_write_bytes(target, b"new")
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.png"]


def test_atomic_path_renames_on_success_and_removes_on_failure(tmp_path):
    target = tmp_path / "m.onnx"
    target.write_bytes(b"old")
    with pytest.raises(OSError, match="m.onnx"):
        with files.atomic_path(target) as tmp:
            tmp.write_bytes(b"half")
            raise OSError(28, "No space left on device", str(tmp))
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["m.onnx"]
    with files.atomic_path(target) as tmp:
        assert tmp.parent == tmp_path and tmp.name.endswith(files.TMP_SUFFIX)
        tmp.write_bytes(b"new")
        assert target.read_bytes() == b"old"      # the final name changes only at the end
    assert target.read_bytes() == b"new"
    assert [p.name for p in tmp_path.iterdir()] == ["m.onnx"]


def test_atomic_writes_get_normal_permissions(tmp_path):
    import os

    from draco_cli import files

    files.atomic_write_bytes(tmp_path / "x.bin", b"1")
    umask = os.umask(0)
    os.umask(umask)
    assert (tmp_path / "x.bin").stat().st_mode & 0o777 == 0o666 & ~umask
