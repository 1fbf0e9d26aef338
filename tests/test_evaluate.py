"""`draco evaluate`: known answers for its measurements, and the command end to end."""
from __future__ import annotations

import json

import numpy as np
import pytest

from draco_cli import evaluate as E
from draco_cli.dataset import load_dataset, load_instance


@pytest.fixture(scope="module")
def car(rendered):
    info = load_dataset(rendered["car"])
    return load_instance(info, info.instances[0])


def test_nocs_scores_are_zero_for_gt_under_a_known_frame(car):
    rng = np.random.default_rng(0)
    v = 3
    gt, m = car.nocs[v], car.mask[v]
    # A model whose frame is a mirrored, scaled, shifted copy of the GT frame.
    A = np.diag([-1.0, 1.0, 1.0]) @ np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]], float)
    pred = np.where(m[..., None], (gt - 0.5) @ A.T * 0.8 + 0.5, 0)
    a, b = E.sample_pairs(pred, m, gt, m, 5000, rng)
    F = E.fit_similarity(a, b)
    assert F.to_json()["reflection"] and np.isclose(F.s, 1 / 0.8)
    row = E.Row()
    doc = E.nocs_scores(row, F, pred, m, gt, m, rng, allow_reflection=True)
    assert row.chamfer_inst[0] < 1e-6 and row.chamfer_canon[0] < 1e-6
    assert row.l1_inst[0] < 1e-3 and row.l1_canon[0] < 1e-3
    assert np.allclose(doc[m], gt[m], atol=1e-6)
    wrong = E.Similarity(1.0, np.eye(3), np.zeros(3))       # no frame correction: large errors
    E.nocs_scores(row, wrong, pred, m, gt, m, rng, allow_reflection=True)
    assert row.chamfer_canon[1] > 1.0 and row.chamfer_inst[1] < 1e-6


def test_pose_scores_of_gt_maps_are_exact(car):
    row = E.Row()
    for v in range(0, len(car.rgb), 6):
        E.pose_scores(row, car.nocs[v], car.mask[v], car.depth[v], car.K, car.T_world_cam[v],
                      car.bbox_extent, seed=v)
    s = E.summarise(row)
    assert max(row.rot_err) < 0.5 and max(row.tra_err) < 0.5
    assert s["pose_map"]["5deg_5cm"] == 100.0 and s["iou_map"]["iou25"] == 100.0


def test_photometric_error_prefers_true_depth(car):
    v = 5
    img = lambda k: car.rgb[k] / 255.0  # noqa: E731
    args = (car.K, car.T_world_cam[v], [car.T_world_cam[v - 1], car.T_world_cam[v + 1]],
            car.mask[v])
    good = E.photometric_error(img(v), [img(v - 1), img(v + 1)], car.depth[v], *args)
    bad = E.photometric_error(img(v), [img(v - 1), img(v + 1)], car.depth[v] * 1.3, *args)
    assert good < 0.6 * bad


def test_evaluate_command_writes_the_report(tiny_models, rendered, tmp_path, capsys):
    pytest.importorskip("torch")
    from draco_cli.cli.app import main
    from draco_cli.train.c3dpo_fit import C3DPOTrainConfig, fit

    # C3DPO from 3 instances generalises to none: for this pipeline test it sees every
    # instance's keypoints (a dataset view whose train split is all instances).
    root = rendered["car"]
    every_split = tmp_path / "all"
    every_split.mkdir()
    for p in root.iterdir():
        if p.name != "dataset.json":
            (every_split / p.name).symlink_to(p)
    meta = json.loads((root / "dataset.json").read_text())
    meta["splits"]["train"] = meta["instances"]
    (every_split / "dataset.json").write_text(json.dumps(meta))
    fit(C3DPOTrainConfig(data=str(every_split), out=str(tmp_path / "c3"), epochs=100,
                         batch_size=16, threads=1, net={"width": 64, "blocks": 1}))
    out = tmp_path / "report"
    code = main(["evaluate", "--model", str(tiny_models["fg"]), "--data", str(rendered["car"]),
                 "--split", "test", "--align-split", "val", "--out", str(out), "--every", "4",
                 "--c3dpo", str(tmp_path / "c3" / "c3dpo.pt"), "-q"])
    assert code == 0, capsys.readouterr().err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["ransac_threshold"] == {"model": 0.07, "oracle": 0.03}
    for row in ("model", "oracle"):
        r = metrics["summary"][row]
        assert r["views"] > 0 and np.isfinite(r["chamfer_recon_canon"])
        assert 0 <= r["pose_map"]["30deg_15cm"] <= 100
    # The Oracle (true depth, our canonicalization) beats a random network.
    assert (metrics["summary"]["oracle"]["chamfer_recon_canon"]
            < metrics["summary"]["model"]["chamfer_recon_canon"])
    text = (out / "report.md").read_text()
    assert "Chamfer recon+canon" in text and "## Definitions" in text
    for png in ("map_rotation.png", "map_translation.png", "example.png"):
        assert (out / png).stat().st_size > 0
    assert main(["evaluate", "--model", str(tiny_models["stage1"]), "--data",
                 str(rendered["car"]), "--out", str(tmp_path / "r2")]) == 2
    assert "no trained NOCS head" in capsys.readouterr().err
