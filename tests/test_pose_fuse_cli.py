"""`draco pose` and `draco fuse` end to end on rendered views (ground-truth maps)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from draco_cli.dataset import load_dataset, load_instance
from draco_cli.metrics import chamfer_distance, rotation_error_deg
from clitools import run  # noqa: E402


@pytest.mark.parametrize("category", ["car", "airplane"])
def test_pose_from_ground_truth_maps_matches_the_dataset(rendered, category, capsys, tmp_path):
    info = load_dataset(rendered[category])
    worst = [0.0, 0.0, 0.0]
    for name in info.instances:
        data = load_instance(info, name)
        folder = info.root / name
        for v in range(0, len(data.rgb), 3):
            stem = folder / f"{v:03d}"
            code, out, err = run(["pose", f"{stem}.rgb.png", "-K", folder / "cameras.json",
                                  "--nocs", f"{stem}.nocs.png", "--mask", f"{stem}.mask.png",
                                  "--depth", f"{stem}.depth.png", "--json"], capsys)
            assert code == 0, err
            pose = json.loads(out)
            T = np.linalg.inv(data.T_world_cam[v])   # object (world) -> camera
            dist = np.linalg.norm(T[:3, 3])
            worst[0] = max(worst[0], rotation_error_deg(np.array(pose["rotation"]), T[:3, :3]))
            worst[1] = max(worst[1], np.linalg.norm(np.array(pose["translation"]) - T[:3, 3])
                           / dist)
            worst[2] = max(worst[2], abs(pose["scale"] - data.diagonal) / data.diagonal)
    assert worst[0] < 0.5 and worst[1] < 0.005 and worst[2] < 0.005, worst


def test_pose_writes_json_and_overlay(rendered, capsys, tmp_path):
    folder = rendered["car"] / "car_00000"
    code, _, err = run(["pose", folder / "002.rgb.png", "-K", folder / "cameras.json",
                        "--nocs", folder / "002.nocs.png", "--depth", folder / "002.depth.png",
                        "--out", tmp_path / "p.json", "--overlay", tmp_path / "o.png",
                        "--object-size", "2.0"], capsys)
    assert code == 0, err
    pose = json.loads((tmp_path / "p.json").read_text())
    assert pose["scale"] == pytest.approx(2.0) and len(pose["box_corners"]) == 8
    assert np.allclose(np.array(pose["T_cam_obj"])[:3, :3], 2.0 * np.array(pose["rotation"]))
    assert (tmp_path / "o.png").stat().st_size > 0
    # One clear pose: not ambiguous; the fields are there all the same.
    assert pose["ambiguous"] is False and isinstance(pose["alternatives"], list)
    assert 0.5 < pose["score"] <= 1.0


def _two_pose_maps(folder, size=64):
    """A photo, K, mask, depth (.npy) and a NOCS map whose pixels, in a checkerboard,
    follow pose A or pose A turned 180 deg about the object's up axis: two equally
    supported poses. Returns the argv tail for draco pose and (R_a, R_b)."""
    from draco_cli import files
    from draco_cli.geometry.camera import backproject
    from test_pose import random_rotation

    rng = np.random.default_rng(5)
    K = np.array([[70.0, 0, (size - 1) / 2], [0, 70.0, (size - 1) / 2], [0, 0, 1]])
    v, u = np.mgrid[0:size, 0:size]
    mask = (u - size / 2) ** 2 + (v - size / 2) ** 2 < (0.4 * size) ** 2
    depth = np.where(mask, 2.0 + 0.3 * np.sin(u / 7.0) * np.cos(v / 9.0), 0.0)
    X = backproject(depth, K)
    t, s = X[mask].mean(0), 4.0
    Ra = random_rotation(rng)
    Rb = Ra @ np.diag([-1.0, 1.0, -1.0])
    nocs = np.where(((u + v) % 2 == 0)[..., None], 0.5 + (X - t) @ Ra / s,
                    0.5 + (X - t) @ Rb / s)
    assert (nocs[mask] > 0.05).all() and (nocs[mask] < 0.95).all()
    files.write_png(folder / "rgb.png", np.full((size, size, 3), 128, np.uint8))
    files.write_png(folder / "nocs.png", files.encode_nocs(nocs, mask))
    files.write_png(folder / "mask.png", files.encode_mask(mask))
    np.save(folder / "depth.npy", depth.astype(np.float32))
    (folder / "K.json").write_text(json.dumps({"K": K.tolist()}))
    return [folder / "rgb.png", "-K", folder / "K.json", "--nocs", folder / "nocs.png",
            "--mask", folder / "mask.png", "--depth", folder / "depth.npy"], (Ra, Rb)


def test_pose_reports_an_ambiguous_pose_with_both_candidates(capsys, tmp_path):
    argv, (Ra, Rb) = _two_pose_maps(tmp_path)
    code, out, err = run(["pose", *argv, "--json"], capsys)
    assert code == 0, err
    pose = json.loads(out)
    assert pose["ambiguous"] is True
    rival = max(pose["alternatives"], key=lambda a: a["score"])
    assert rival["score"] >= 0.9 * pose["score"] and rival["angle_to_best_deg"] > 179
    got = [np.array(pose["rotation"]), np.array(rival["rotation"])]
    assert min(rotation_error_deg(got[0], Ra), rotation_error_deg(got[1], Ra)) < 0.5
    assert min(rotation_error_deg(got[0], Rb), rotation_error_deg(got[1], Rb)) < 0.5
    assert set(rival) == {"rotation", "translation", "scale", "size", "score",
                          "angle_to_best_deg"}
    code, out, err = run(["pose", *argv], capsys)      # the summary line says so too
    assert code == 0 and "ambiguous: a pose 180 deg away scores" in out, out


def test_pose_same_at_twice_the_resolution(rendered, capsys, tmp_path):
    """The maps upsampled 2x, with cameras.json rescaled to the new size (pixel centres),
    give the 1x pose: the number of points and the K scaling change nothing."""
    import cv2

    from draco_cli import files

    folder = rendered["car"] / "car_00000"
    base = ["-K", folder / "cameras.json", "--depth-scale", "0.0001", "--json"]
    code, out, err = run(["pose", folder / "004.rgb.png", "--nocs", folder / "004.nocs.png",
                          "--mask", folder / "004.mask.png", "--depth", folder / "004.depth.png",
                          *base], capsys)
    assert code == 0, err
    one = json.loads(out)
    for name in ("rgb", "nocs", "mask", "depth"):
        img = cv2.imread(str(folder / f"004.{name}.png"), cv2.IMREAD_UNCHANGED)
        big = cv2.resize(img, (2 * img.shape[1], 2 * img.shape[0]),
                         interpolation=cv2.INTER_NEAREST)
        cv2.imwrite(str(tmp_path / f"{name}.png"), big)
    code, out, err = run(["pose", tmp_path / "rgb.png", "--nocs", tmp_path / "nocs.png",
                          "--mask", tmp_path / "mask.png", "--depth", tmp_path / "depth.png",
                          *base], capsys)
    assert code == 0, err
    two = json.loads(out)
    assert two["num_points"] == 4 * one["num_points"]
    assert np.allclose(np.array(two["intrinsics"])[:2, :2], 2 * np.array(one["intrinsics"])[:2, :2])
    assert rotation_error_deg(np.array(one["rotation"]), np.array(two["rotation"])) < 0.3
    dist = np.linalg.norm(one["translation"])
    assert np.linalg.norm(np.subtract(one["translation"], two["translation"])) < 0.003 * dist
    assert two["scale"] == pytest.approx(one["scale"], rel=0.003)


@pytest.mark.parametrize("change, needle", [
    (lambda a, t: a.__setitem__(a.index("--nocs") + 1, t / "none.png"), "none.png: file not found"),
    (lambda a, t: a.__setitem__(a.index("-K") + 1, t / "K.json"), "K.json: no such file"),
    (lambda a, t: a.__setitem__(a.index("--depth") + 1, t / "small.png"), "small.png: is 40x30"),
    (lambda a, t: a.__setitem__(a.index("--mask") + 1, t / "empty.png"), "the mask is empty"),
    (lambda a, t: a.__setitem__(a.index("--depth") + 1, t / "zero.npy"), "valid depth"),
    (lambda a, t: a.__setitem__(slice(a.index("--nocs"), a.index("--nocs") + 2),
                                ["--model", "boat"]), "boat: no such model"),
])
def test_pose_bad_input_one_line(rendered, capsys, tmp_path, change, needle):
    import cv2

    folder = rendered["car"] / "car_00000"
    cv2.imwrite(str(tmp_path / "small.png"), np.zeros((30, 40), np.uint16))
    cv2.imwrite(str(tmp_path / "empty.png"), np.zeros((80, 96), np.uint8))
    np.save(tmp_path / "zero.npy", np.zeros((80, 96), np.float32))
    argv = ["pose", folder / "001.rgb.png", "-K", folder / "cameras.json",
            "--nocs", folder / "001.nocs.png", "--mask", folder / "001.mask.png",
            "--depth", folder / "001.depth.png", "--depth-scale", "0.0001",
            "--out", tmp_path / "p.json"]
    change(argv, tmp_path)
    code, out, err = run(argv, capsys)
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "p.json").exists()


def test_fuse_ground_truth_views_rebuilds_the_surface(rendered, capsys, tmp_path):
    import open3d as o3d

    info = load_dataset(rendered["car"])
    name = info.instances[0]
    data = load_instance(info, name)
    code, out, err = run(["fuse", info.root / name, "-o", tmp_path / "car.ply", "--json",
                          "-q"], capsys)
    assert code == 0, err
    stats = json.loads(out)
    assert stats["views"] == len(data.rgb) and stats["points_out"] > 1000
    cloud = np.asarray(o3d.io.read_point_cloud(str(tmp_path / "car.ply")).points)
    # Reference: every object pixel of every view, in NOCS.
    reference = np.concatenate([data.nocs[v][data.mask[v]] for v in range(len(data.rgb))])
    assert chamfer_distance(cloud, reference) < 1e-5
    # The fused cloud spans the instance's box in NOCS.
    extent = np.ptp(cloud, axis=0) * data.diagonal
    box = np.ptp(reference, axis=0) * data.diagonal
    assert np.allclose(extent, box, atol=0.03)


def test_fuse_skips_bad_views_and_says_so(rendered, capsys, tmp_path):
    folder = rendered["airplane"] / load_dataset(rendered["airplane"]).instances[0]
    bad = tmp_path / "broken.nocs.png"
    bad.write_bytes(b"nope")
    code, out, err = run(["fuse", folder / "000.nocs.png", bad, "-o", tmp_path / "a.ply", "-q"],
                         capsys)
    assert code == 1 and "broken.nocs.png: not a readable image" in err
    assert (tmp_path / "a.ply").exists()
    code, _, err = run(["fuse", bad, "-o", tmp_path / "b.ply", "-q"], capsys)
    # No usable view at all is bad input: exit 2, the view's problem in one line.
    assert code == 2 and not (tmp_path / "b.ply").exists()
    assert "broken.nocs.png: not a readable image" in err and len(err.strip().splitlines()) == 1
    code, _, err = run(["fuse", folder / "000.nocs.png", "-o", tmp_path / "c.txt"], capsys)
    assert code == 2 and "must be a .ply" in err


def test_fuse_scale_from_a_pose(rendered, capsys, tmp_path):
    import open3d as o3d

    folder = rendered["car"] / "car_00000"
    run(["pose", folder / "000.rgb.png", "-K", folder / "cameras.json", "--nocs",
         folder / "000.nocs.png", "--depth", folder / "000.depth.png", "--out",
         tmp_path / "p.json"], capsys)
    code, _, err = run(["fuse", folder, "-o", tmp_path / "m.ply", "--scale-from",
                        tmp_path / "p.json", "-q", "--no-clean"], capsys)
    assert code == 0, err
    pts = np.asarray(o3d.io.read_point_cloud(str(tmp_path / "m.ply")).points)
    diagonal = json.loads((folder / "instance.json").read_text())["diagonal"]
    assert np.linalg.norm(np.ptp(pts, axis=0)) == pytest.approx(diagonal, rel=0.02)
    code, _, err = run(["fuse", folder, "-o", tmp_path / "n.ply", "--scale-from",
                        folder / "cameras.json"], capsys)
    assert code == 2 and "not a pose JSON" in err


def test_unwritable_outputs_one_line(rendered, capsys, tmp_path):
    folder = rendered["car"] / "car_00000"
    nowhere = tmp_path / "missing-dir"
    code, _, err = run(["pose", folder / "000.rgb.png", "-K", folder / "cameras.json",
                        "--nocs", folder / "000.nocs.png", "--depth", folder / "000.depth.png",
                        "--out", nowhere / "p.json"], capsys)
    # A missing folder is bad input (exit 2), refused before anything is read.
    assert code == 2 and "cannot write" in err and len(err.strip().splitlines()) == 1
    code, _, err = run(["fuse", folder / "000.nocs.png", "-o", nowhere / "c.ply", "-q"], capsys)
    assert code == 2 and "cannot write" in err and len(err.strip().splitlines()) == 1
    assert not nowhere.exists()
