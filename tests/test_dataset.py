"""The draco-synth/1 format: loading, validation errors, determinism, resume."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from draco_cli.dataset import DatasetError, load_dataset, load_instance
from draco_cli.synth.generate import RenderError, RenderSettings, render_dataset
from clitools import file_digests  # noqa: E402

TINY = RenderSettings("car", 3, 3, 48, 40, seed=3)


def test_round_trip(rendered):
    info = load_dataset(rendered["car"])
    assert info.category == "car" and (info.width, info.height) == (96, 80)
    assert sorted(sum(info.splits.values(), [])) == sorted(info.instances)
    data = load_instance(info, info.instances[0])
    v = len(data.T_world_cam)
    assert data.rgb.shape == (v, 80, 96, 3) and data.rgb.dtype == np.uint8
    assert data.mask.shape == (v, 80, 96) and data.mask.dtype == bool
    assert data.depth.shape == (v, 80, 96) and data.nocs.shape == (v, 80, 96, 3)
    assert data.keypoints.shape == (v, len(info.keypoint_names), 3)
    assert np.all(data.depth[~data.mask] == 0) and np.all(data.nocs[~data.mask] == 0)
    assert data.nocs[data.mask].min() >= 0 and data.nocs[data.mask].max() <= 1
    # Training-only loading skips the evaluation maps.
    assert load_instance(info, info.instances[0], ground_truth=False).depth is None


def test_same_seed_same_bytes_any_worker_count(tmp_path):
    render_dataset(TINY, tmp_path / "a", workers=1)
    render_dataset(TINY, tmp_path / "b", workers=2)
    assert file_digests(tmp_path / "a") == file_digests(tmp_path / "b")
    other = RenderSettings("car", 3, 3, 48, 40, seed=4)
    render_dataset(other, tmp_path / "c")
    assert file_digests(tmp_path / "a") != file_digests(tmp_path / "c")


def test_rerun_continues_an_interrupted_render(tmp_path):
    full = tmp_path / "full"
    render_dataset(TINY, full)
    part = tmp_path / "part"
    render_dataset(TINY, part)
    # An interruption: one instance never renamed into place, a stale temp folder.
    shutil.rmtree(part / "car_00001")
    (part / ".tmp-car_00001-123").mkdir()
    (part / ".tmp-car_00001-123" / "000.rgb.png").write_bytes(b"half")
    done = render_dataset(TINY, part)
    assert done == TINY.views  # only the missing instance was rendered
    assert file_digests(part) == file_digests(full)


def test_foreign_folder_refused_even_with_overwrite(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    for overwrite in (False, True):       # --overwrite never deletes files not ours
        with pytest.raises(RenderError, match="not a draco dataset.*--overwrite"):
            render_dataset(TINY, out, overwrite=overwrite)
        assert (out / "notes.txt").read_text() == "mine"
    (out / "notes.txt").unlink()
    render_dataset(TINY, out)
    # A dataset with other settings is refused too, and replaced with --overwrite.
    other = RenderSettings("car", 2, 3, 48, 40, seed=9, randomize=())
    with pytest.raises(RenderError, match="other settings"):
        render_dataset(other, out)
    render_dataset(other, out, overwrite=True)
    assert sorted(p.name for p in out.iterdir()) == ["car_00000", "car_00001", "dataset.json"]
    # A dataset with a user file beside it: --overwrite refuses rather than delete it.
    (out / "notes.txt").write_text("mine")
    with pytest.raises(RenderError, match="notes.txt besides the dataset"):
        render_dataset(TINY, out, overwrite=True)
    assert (out / "notes.txt").read_text() == "mine" and (out / "car_00001").is_dir()


@pytest.mark.parametrize("bad", [
    RenderSettings("boat", 1, 1, 32, 32, 0),
    RenderSettings("car", 0, 1, 32, 32, 0),
    RenderSettings("car", 1, 0, 32, 32, 0),
    RenderSettings("car", 1, 1, 0, 32, 0),
])
def test_bad_settings(tmp_path, bad):
    with pytest.raises(RenderError):
        render_dataset(bad, tmp_path / "x")
    assert not (tmp_path / "x").exists()


@pytest.fixture()
def tiny_copy(tmp_path, rendered):
    root = tmp_path / "copy"
    shutil.copytree(rendered["airplane"], root)
    return root


def _edit_json(path: Path, fn) -> None:
    obj = json.loads(path.read_text())
    fn(obj)
    path.write_text(json.dumps(obj))


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.update(format="other/9"), r"dataset.json: format"),
    (lambda d: d.pop("image_size"), r"dataset.json: image_size: missing"),
    (lambda d: d.update(image_size=[96]), r"dataset.json: image_size"),
    (lambda d: d.update(depth_scale=-1), r"dataset.json: depth_scale"),
    (lambda d: d["splits"]["train"].append("ghost"), r"dataset.json: splits.train"),
])
def test_malformed_dataset_json(tiny_copy, edit, message):
    _edit_json(tiny_copy / "dataset.json", edit)
    with pytest.raises(DatasetError, match=message):
        load_dataset(tiny_copy)


def _first(root: Path) -> str:
    return load_dataset(root).instances[0]


@pytest.mark.parametrize("edit, message", [
    (lambda c: c.update(K=[[1, 0], [0, 1]]), r"cameras.json: K: expected shape"),
    (lambda c: c["K"][0].__setitem__(0, -5.0), r"cameras.json: K: focal"),
    (lambda c: c["K"][0].__setitem__(2, 1e4), r"cameras.json: K: principal point"),
    (lambda c: c["views"][2]["T_world_cam"][0].__setitem__(0, 3.0),
     r"views\[2\].T_world_cam: rotation"),
    (lambda c: c["views"][1].pop("keypoints"), r"views\[1\]: keypoints: missing"),
    (lambda c: c["views"][0]["keypoints"][0].__setitem__(2, 0.5),
     r"views\[0\].keypoints: visibility"),
])
def test_malformed_cameras(tiny_copy, edit, message):
    name = _first(tiny_copy)
    _edit_json(tiny_copy / name / "cameras.json", edit)
    info = load_dataset(tiny_copy)
    with pytest.raises(DatasetError, match=message):
        load_instance(info, name)


def test_broken_image_files(tiny_copy):
    name = _first(tiny_copy)
    info = load_dataset(tiny_copy)
    (tiny_copy / name / "001.rgb.png").write_bytes(b"")
    with pytest.raises(DatasetError, match=r"001.rgb.png: file is empty"):
        load_instance(info, name)
    (tiny_copy / name / "001.rgb.png").write_bytes(b"not a png at all")
    with pytest.raises(DatasetError, match=r"001.rgb.png: not a readable image"):
        load_instance(info, name)
    shutil.copy(tiny_copy / name / "000.mask.png", tiny_copy / name / "001.rgb.png")
    (tiny_copy / name / "002.mask.png").unlink()
    with pytest.raises(DatasetError, match=r"002.mask.png: file not found"):
        load_instance(info, name)


def test_missing_instance_folder(tiny_copy):
    name = _first(tiny_copy)
    shutil.rmtree(tiny_copy / name)
    with pytest.raises(DatasetError, match="instance folder missing"):
        load_instance(load_dataset(tiny_copy), name)
