"""`draco predict` and the runtime, end to end with a tiny exported model."""
from __future__ import annotations

import json
import shutil

import cv2
import numpy as np
import pytest

torch = pytest.importorskip("torch")

from draco_cli.letterbox import Letterbox  # noqa: E402
from draco_cli.runtime import Model, ModelError, resolve  # noqa: E402
from clitools import run  # noqa: E402


def test_letterbox_is_exact_on_a_pattern():
    for w, h in ((200, 100), (64, 96), (640, 480), (64, 64)):
        lb = Letterbox.fit(w, h, 64, 64)
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        pattern = np.stack([xx / w, yy / h, xx * 0 + 0.5], -1)
        back = lb.backward(lb.forward(pattern))
        assert back.shape == pattern.shape
        k = int(np.ceil(1 / min(lb.sx, 1))) + 1   # border band the resampling clamps
        assert np.abs(back - pattern)[k:-k, k:-k].max() < 2e-3


def test_batched_equals_one_by_one(tiny_models, rendered):
    m = Model(str(tiny_models["full"]), threads=1)
    imgs = [cv2.imread(str(p))[..., ::-1].astype(np.float32) / 255
            for p in sorted((rendered["car"] / "car_00000").glob("00[0-4].rgb.png"))]
    imgs[1] = imgs[1][:, :60]                                  # another size in the batch
    together = m.predict(imgs, batch=8)
    alone = [m.predict([im], batch=1)[0] for im in imgs]
    for a, b, im in zip(together, alone, imgs):
        assert a["depth"].shape == im.shape[:2] and a["nocs"].shape == im.shape
        for k in a:
            assert np.allclose(a[k], b[k], atol=1e-5)


def test_predict_one_image_full_model(tiny_models, rendered, tmp_path, capsys):
    img = rendered["car"] / "car_00000" / "000.rgb.png"
    code, out, err = run(["predict", img, "--out", tmp_path / "n.png", "--depth",
                          tmp_path / "d.png", "--mask", tmp_path / "m.png", "--model",
                          tiny_models["full"], "-q"], capsys)
    assert code == 0, err
    for name in ("n.png", "d.png", "m.png"):
        assert cv2.imread(str(tmp_path / name), cv2.IMREAD_UNCHANGED).shape[:2] == (80, 96)
    assert json.loads((tmp_path / "d.json").read_text())["depth_scale"] > 0


def test_stage1_model_says_nocs_needs_the_full_model(tiny_models, rendered, tmp_path, capsys):
    img = rendered["car"] / "car_00000" / "000.rgb.png"
    code, _, err = run(["predict", img, "--out", tmp_path / "x.nocs.png", "--model",
                        tiny_models["stage1"], "-q"], capsys)
    assert code == 1 and "NOCS needs the full model" in err
    assert not (tmp_path / "x.nocs.png").exists()
    assert (tmp_path / "x.depth.png").exists() and (tmp_path / "x.mask.png").exists()


def test_out_dir_feeds_pose_and_fuse(tiny_models, rendered, tmp_path, capsys):
    folder = rendered["car"] / "car_00000"
    imgs = sorted(folder.glob("00[0-3].rgb.png"))
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not an image")
    empty = tmp_path / "empty.png"
    empty.write_bytes(b"")
    code, out, err = run(["predict", *imgs, bad, empty, "--out-dir", tmp_path / "o",
                          "--model", tiny_models["full"], "--raw", "--json", "-q"], capsys)
    assert code == 1 and "bad.png: not a readable image" in err and "empty.png: file is empty" in err
    summaries = json.loads(out)
    assert len(summaries) == 4
    for p in imgs:
        stem = tmp_path / "o" / p.name.replace(".rgb.png", "")
        for suffix in (".nocs.png", ".mask.png", ".depth.png", ".rgb.png", ".npz", ".depth.json"):
            assert stem.with_name(stem.name + suffix).exists(), suffix
    code, _, err = run(["fuse", tmp_path / "o", "-o", tmp_path / "f.ply", "-q", "--no-clean"],
                       capsys)
    assert code in (0, 1), err  # a random net may leave a view without object pixels
    first = tmp_path / "o" / "000"
    code, _, err = run(["pose", f"{first}.rgb.png", "-K", folder / "cameras.json", "--nocs",
                        f"{first}.nocs.png", "--mask", f"{first}.mask.png", "--depth",
                        f"{first}.depth.png"], capsys)
    assert "depth-scale" not in err  # found in the sidecar


def test_model_registry_checks_the_card(tiny_models, tmp_path):
    copy = tmp_path / "m.onnx"
    shutil.copy(tiny_models["full"], copy)
    with pytest.raises(ModelError, match="card m.json missing"):
        resolve(str(copy))
    card = json.loads(tiny_models["full"].with_suffix(".json").read_text())
    card["sha256"] = "0" * 64
    copy.with_suffix(".json").write_text(json.dumps(card))
    with pytest.raises(ModelError, match="sha256 differs"):
        resolve(str(copy))
    with pytest.raises(ModelError, match="no such model"):
        resolve("boat")


def test_shipped_models_match_their_cards_and_run():
    from pathlib import Path

    import draco_cli
    from draco_cli.files import read_photo
    from draco_cli.runtime import shipped_models

    models = shipped_models()
    if not models:
        pytest.skip("no model shipped in this checkout")
    folder = Path(draco_cli.__file__).parent / "examples"
    for name, path in models.items():
        m = Model(name, threads=1)                   # car-int8: the car's examples
        category = m.card.get("category") or name
        imgs = [read_photo(p) for p in sorted(folder.glob(f"{category}_*.png"))]
        assert imgs, f"no example photos for {name}"
        for img, out in zip(imgs, m.predict(imgs)):
            assert out["depth"].shape == img.shape[:2]
            assert (out["mask"] > 0.5).sum() > 100        # it finds the object


def test_pose_and_fuse_from_photos(tiny_models, rendered, tmp_path, capsys):
    folder = rendered["car"] / "car_00000"
    img = folder / "000.rgb.png"
    code, out, err = run(["pose", img, "-K", folder / "cameras.json", "--model",
                          tiny_models["fg"], "--json", "--out", tmp_path / "p.json",
                          "--overlay", tmp_path / "o.png"], capsys)
    assert code == 0, err
    rec = json.loads(out)
    assert rec["predicted"] == ["mask", "nocs", "depth"] and rec["num_points"] == 80 * 96
    assert rec["units"].startswith("model depth")
    assert rec["ransac_threshold"] == 0.07           # the card's, for the model's depth
    assert rec["depth_calibration"] == 1.0           # the tiny model's card has none
    assert json.loads((tmp_path / "p.json").read_text()) == rec
    assert cv2.imread(str(tmp_path / "o.png")).shape[:2] == (80, 96)
    # Measured depth and mask given: only NOCS comes from the model.
    code, out, err = run(["pose", img, "-K", folder / "cameras.json", "--model",
                          tiny_models["fg"], "--depth", folder / "000.depth.png",
                          "--mask", folder / "000.mask.png", "--json"], capsys)
    assert code == 0, err
    rec = json.loads(out)
    gt_mask = cv2.imread(str(folder / "000.mask.png"), cv2.IMREAD_UNCHANGED) > 0
    assert rec["predicted"] == ["nocs"] and rec["num_points"] == gt_mask.sum()
    assert rec["units"] == "depth map units" and rec["ransac_threshold"] == 0.03
    assert rec["depth_calibration"] is None

    code, _, err = run(["pose", img, "-K", folder / "cameras.json", "--model",
                        tiny_models["stage1"]], capsys)
    assert code == 2 and "no trained NOCS head" in err and "--nocs" in err

    views = sorted(folder.glob("00[0-5].rgb.png"))
    code, out, err = run(["fuse", *views, "-o", tmp_path / "f.ply", "--model",
                          tiny_models["fg"], "--no-clean", "--json", "-q"], capsys)
    assert code == 0, err
    stats = json.loads(out)
    assert stats["views"] == len(views) and stats["points_in"] == len(views) * 80 * 96
    import open3d as o3d

    cloud = o3d.io.read_point_cloud(str(tmp_path / "f.ply"))
    assert len(cloud.points) == stats["points_out"]
    # Colours come from the photos: their mean matches the photos' mean colour.
    photos = np.concatenate([cv2.imread(str(v))[..., ::-1].reshape(-1, 3) / 255 for v in views])
    assert np.allclose(np.asarray(cloud.colors).mean(0), photos.mean(0), atol=2e-3)
    code, _, err = run(["fuse", *views, "-o", tmp_path / "g.ply", "--model",
                        tiny_models["stage1"], "-q"], capsys)
    assert code == 2 and "no trained NOCS head" in err and not (tmp_path / "g.ply").exists()
    code, _, err = run(["fuse", views[0], tmp_path / "missing.jpg", "-o", tmp_path / "h.ply",
                        "--model", tiny_models["fg"], "-q", "--no-clean"], capsys)
    assert code == 1 and "missing.jpg: file not found" in err


def test_python_api_names_resolve():
    import draco_cli

    for name in draco_cli.__all__:
        assert getattr(draco_cli, name) is not None, name


def test_shards_merge_to_the_single_run(tiny_models, rendered, tmp_path, capsys):
    imgs = sorted((rendered["car"] / "car_00000").glob("00[0-4].rgb.png"))
    common = ["--model", tiny_models["full"], "--raw", "--batch", "2", "-q"]
    assert run(["predict", *imgs, "--out-dir", tmp_path / "one", *common], capsys)[0] == 0
    for k in range(3):
        code, _, err = run(["predict", *imgs, "--out-dir", tmp_path / "merged", "--shard",
                            f"{k}/3", *common], capsys)
        assert code == 0, err
    one, merged = (sorted((tmp_path / d).iterdir()) for d in ("one", "merged"))
    assert [p.name for p in one] == [p.name for p in merged] and len(one) >= 15
    for a, b in zip(one, merged):
        if a.suffix == ".npz":     # zip members carry no time stamp from numpy; compare arrays
            with np.load(a) as x, np.load(b) as y:
                assert all(np.array_equal(x[k], y[k]) for k in x.files)
        else:
            assert a.read_bytes() == b.read_bytes(), a.name
    code, _, err = run(["predict", imgs[0], "--out", tmp_path / "x.png", "--shard", "0/2",
                        *common[:2]], capsys)
    assert code == 2 and "--shard goes with --out-dir" in err
