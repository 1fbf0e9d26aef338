"""Every intrinsics format gives the same K; the Open3D column-major trap; validation."""
from __future__ import annotations

import json

import numpy as np
import pytest

from draco_cli.geometry.intrinsics import Intrinsics, IntrinsicsError, load_intrinsics

K = np.array([[600.0, 0, 320.5], [0, 610.0, 240.25], [0, 0, 1]])


def write(tmp_path, name, obj):
    p = tmp_path / name
    p.write_text(obj if isinstance(obj, str) else json.dumps(obj))
    return str(p)


@pytest.fixture()
def files(tmp_path):
    return {
        "fxfy": write(tmp_path, "a.json", {"fx": 600, "fy": 610, "cx": 320.5, "cy": 240.25,
                                           "width": 640, "height": 480}),
        "K": write(tmp_path, "b.json", {"K": K.tolist(), "width": 640, "height": 480}),
        "K9": write(tmp_path, "c.json", {"K": K.reshape(-1).tolist()}),
        "bop_scene": write(tmp_path, "scene_camera.json",
                           {"0": {"cam_K": K.reshape(-1).tolist(), "depth_scale": 1.0},
                            "7": {"cam_K": (K * [[2], [2], [1]]).reshape(-1).tolist()}}),
        "bop_camera": write(tmp_path, "camera.json", {"cx": 320.5, "cy": 240.25,
                                                      "depth_scale": 0.1, "fx": 600.0,
                                                      "fy": 610.0, "height": 480,
                                                      "width": 640}),
        "open3d": write(tmp_path, "o3d.json", {"width": 640, "height": 480,
                                               "intrinsic_matrix": K.T.reshape(-1).tolist()}),
        "ros": write(tmp_path, "cam.yaml", "image_width: 640\nimage_height: 480\n"
                     "camera_name: rgb\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
                     "  data: [600.0, 0.0, 320.5,\n         0.0, 610.0, 240.25, 0.0, 0.0, 1.0]\n"
                     "distortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n"
                     "  cols: 5\n  data: [0, 0, 0, 0, 0]\n"),
    }


def test_every_format_gives_the_same_K(files):
    for name, path in files.items():
        assert np.allclose(load_intrinsics(path).K, K), name


def test_bop_scene_camera_by_image_id(files):
    assert load_intrinsics(files["bop_scene"], image_id=7).fx == 1200
    with pytest.raises(IntrinsicsError, match="no entry for image id 3"):
        load_intrinsics(files["bop_scene"], image_id=3)


def test_open3d_matrix_read_row_major_is_caught(tmp_path):
    # The trap: Open3D stores intrinsic_matrix column-major; as "K" it is wrong.
    path = write(tmp_path, "trap.json", {"K": K.T.reshape(-1).tolist()})
    with pytest.raises(IntrinsicsError, match="column-major"):
        load_intrinsics(path)


def test_presets():
    assert load_intrinsics("nocs-real").fx == pytest.approx(591.0125)
    assert load_intrinsics("draco-synth-128").cx == pytest.approx(63.5)


@pytest.mark.parametrize("obj, message", [
    ({"fx": -1, "fy": 600, "cx": 10, "cy": 10}, "focal lengths must be positive"),
    ({"fx": "a", "fy": 600, "cx": 10, "cy": 10}, "fx: not a number"),
    ({"fx": 600, "fy": 600, "cx": 10}, "cy: missing"),
    ({"fx": 600, "fy": 600, "cx": 900, "cy": 10, "width": 640, "height": 480},
     "principal point"),
    ({"K": [1, 2, 3]}, "expected 9 numbers"),
    ({"K": [[600, 0, 1], [0, 600, 1], [0, 0, 1e309]]}, "non-finite"),
    ({"camera": 1}, "no intrinsics found"),
])
def test_validation_names_file_and_field(tmp_path, obj, message):
    path = write(tmp_path, "bad.json", obj)
    with pytest.raises(IntrinsicsError, match=message) as e:
        load_intrinsics(path)
    assert str(e.value).startswith(path)


def test_missing_file_and_bad_json(tmp_path):
    with pytest.raises(IntrinsicsError, match="no such file"):
        load_intrinsics(str(tmp_path / "none.json"))
    with pytest.raises(IntrinsicsError, match="not valid JSON"):
        load_intrinsics(write(tmp_path, "x.json", "{"))


def test_resize_and_crop_follow_pixel_centres():
    cam = Intrinsics(100, 100, 31.5, 23.5, 64, 48)   # centred principal point
    half = cam.resized(32, 24)
    assert (half.fx, half.cx, half.cy) == (50, 15.5, 11.5)   # still centred
    crop = cam.cropped(10, 5, 40, 30)
    assert (crop.cx, crop.cy) == (21.5, 18.5)
    assert np.allclose(cam.for_image(128, 96).K, cam.resized(128, 96).K)
    with pytest.raises(IntrinsicsError, match="aspect"):
        cam.for_image(64, 64)
