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
    assert E.nocs_scores(row, F, pred, m, gt, m, rng, allow_reflection=True)
    assert row.chamfer_inst[0] < 1e-6 and row.chamfer_canon[0] < 1e-6
    assert row.l1_inst[0] < 1e-3 and row.l1_canon[0] < 1e-3
    assert np.allclose(F(pred[m]), gt[m], atol=1e-6)
    wrong = E.Similarity(1.0, np.eye(3), np.zeros(3))       # no frame correction: large errors
    E.nocs_scores(row, wrong, pred, m, gt, m, rng, allow_reflection=True)
    assert row.chamfer_canon[1] > 1.0 and row.chamfer_inst[1] < 1e-6
    few = np.zeros_like(m)
    few[tuple(np.argwhere(m)[:9].T)] = True          # under 10 points: not scored
    assert not E.nocs_scores(row, F, pred, few, gt, m, rng, allow_reflection=True)
    assert len(row.chamfer_canon) == 2
    apart = np.zeros_like(m)                                    # 10+ points, none on the GT
    apart[tuple(np.argwhere(~m)[:20].T)] = True
    assert E.nocs_scores(row, F, pred, apart, gt, m, rng, allow_reflection=True)
    assert len(row.chamfer_canon) == 3 and len(row.l1_canon) == 2
    assert np.isfinite(E.summarise(row)["l1_recon_canon"])


def test_pose_scores_of_gt_maps_are_exact(car):
    row = E.Row()
    for v in range(0, len(car.rgb), 6):
        E.pose_scores(row, car.nocs[v], car.mask[v], car.depth[v], car.K, car.T_world_cam[v],
                      car.bbox_extent, seed=v)
    s = E.summarise(row)
    assert max(row.rot_err) < 0.5 and max(row.tra_err) < 0.5
    assert s["pose_map"]["5deg_5cm"] == 100.0 and s["iou_map"]["iou25"] == 100.0


def _random_rotation(rng, deg):
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    a = np.radians(deg)
    Kx = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(a) * Kx + (1 - np.cos(a)) * Kx @ Kx


def _synthetic_row(rng, instances=6, views=5) -> E.Row:
    """A Row of noisy poses (some missed), Chamfers and mask IoUs, instance by instance."""
    row = E.Row()
    for _ in range(instances):
        for _ in range(views):
            T = np.eye(4)
            T[:3, :3] = _random_rotation(rng, rng.uniform(0, 180))
            T[:3, 3] = rng.uniform(-1, 1, 3)
            gt = E.gt_pose(T, [0.4, 0.3, 0.9])
            if rng.uniform() < 0.2:
                E.missed_pose(row, gt)
            else:
                R = _random_rotation(rng, rng.uniform(0, 40)) @ gt["R"]
                t = gt["t"] + rng.normal(0, 0.08, 3)
                row.poses.append({"pred": [{"R": R, "t": t, "size": gt["size"] * 1.1,
                                            "score": rng.uniform()}], "gt": [gt]})
                row.rot_err.append(E.rotation_error_deg(R, gt["R"]))
                row.tra_err.append(100 * float(np.linalg.norm(t - gt["t"])))
            row.chamfer_canon.append(rng.uniform(1, 10))
            row.mask_iou.append(rng.uniform())
        row.multiview.append(rng.uniform(1, 3))
        row.end_instance()
    return row


def test_bootstrap_figures_are_summarise_figures():
    # Each figure the bootstrap recomputes, on all items, is the one summarise reports:
    # the intervals are intervals of the reported numbers.
    row = _synthetic_row(np.random.default_rng(4))
    s = E.summarise(row)
    assert s["instances"] == 6 and 0 < s["pose_map"]["30deg_15cm"] < 100
    for key, (name, statistic) in E.figures(row).items():
        want = s
        for k in key.split("."):
            want = want[k]
        n = len(getattr(row, name))
        if n:
            assert np.isclose(statistic(np.arange(n)), want), key
        else:
            assert want is None, key
    assert np.array_equal(row.groups("multiview"), np.arange(6))
    assert np.array_equal(row.groups("poses"), np.repeat(np.arange(6), 5))


def test_intervals_mirror_the_summary_and_are_seeded():
    row = _synthetic_row(np.random.default_rng(5))
    s, ci = E.summarise(row), E.intervals(row, 300, seed=2)
    assert set(ci["pose_map"]) == set(s["pose_map"]) and set(ci["iou_map"]) == set(s["iou_map"])
    assert ci["depth_l1"] is None and ci["chamfer_recon"] is None     # nothing measured
    lo, hi = ci["pose_map"]["30deg_15cm"]
    assert 0 <= lo < hi <= 100
    lo, hi = ci["chamfer_recon_canon"]
    assert 1 <= lo < s["chamfer_recon_canon"] < hi <= 10
    assert E.intervals(row, 300, seed=2) == ci and E.intervals(row, 300, seed=3) != ci
    # Instances are the unit: one instance resampled alone has no spread.
    one = _synthetic_row(np.random.default_rng(5), instances=1, views=30)
    lo, hi = E.intervals(one, 100)["mask_iou"]
    assert lo == hi == E.summarise(one)["mask_iou"]


def test_photometric_error_prefers_true_depth(car):
    v = 5
    img = lambda k: car.rgb[k] / 255.0  # noqa: E731
    args = (car.K, car.T_world_cam[v], [car.T_world_cam[v - 1], car.T_world_cam[v + 1]],
            car.mask[v])
    good = E.photometric_error(img(v), [img(v - 1), img(v + 1)], car.depth[v], *args)
    bad = E.photometric_error(img(v), [img(v - 1), img(v + 1)], car.depth[v] * 1.3, *args)
    assert good < 0.6 * bad


@pytest.fixture(scope="module")
def c3dpo_all(rendered, tmp_path_factory):
    """(a view of the car dataset whose train split is every instance, a C3DPO fitted on it).

    C3DPO from 3 instances generalises to none: for these pipeline tests it sees every
    instance's keypoints."""
    pytest.importorskip("torch")
    from draco_cli.train.c3dpo_fit import C3DPOTrainConfig, fit

    tmp = tmp_path_factory.mktemp("c3dpo-all")
    root = rendered["car"]
    every_split = tmp / "all"
    every_split.mkdir()
    for p in root.iterdir():
        if p.name != "dataset.json":
            (every_split / p.name).symlink_to(p)
    meta = json.loads((root / "dataset.json").read_text())
    meta["splits"]["train"] = meta["instances"]
    (every_split / "dataset.json").write_text(json.dumps(meta))
    fit(C3DPOTrainConfig(data=str(every_split), out=str(tmp / "c3"), epochs=100,
                         batch_size=16, threads=1, net={"width": 64, "blocks": 1}))
    return every_split, tmp / "c3" / "c3dpo.pt"


def test_evaluate_command_writes_the_report(tiny_models, rendered, c3dpo_all, tmp_path, capsys,
                                           monkeypatch):
    import zlib

    from draco_cli.cli.app import main

    c3 = c3dpo_all[1]
    info = load_dataset(rendered["car"])

    def noisy_depth(net, d):
        # Baseline-kps gets a known, wrong depth (3 % noise on the truth): a random
        # network's depth aligns almost no view (2 of 48 here), too few to test the row on.
        gt = load_instance(info, d.name).depth
        rng = np.random.default_rng(zlib.crc32(d.name.encode()))
        return gt * (1 + 0.03 * rng.standard_normal(gt.shape))

    monkeypatch.setattr(E, "_predicted_depth", noisy_depth)
    out = tmp_path / "report"
    code = main(["evaluate", "--model", str(tiny_models["fg"]), "--data", str(rendered["car"]),
                 "--split", "test", "--align-split", "val", "--out", str(out), "--every", "4",
                 "--c3dpo", str(c3), "--baseline-kps", "--resamples", "200", "-q"])
    assert code == 0, capsys.readouterr().err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["ransac_threshold"] == {"model": 0.07, "oracle": 0.03, "baseline_kps": 0.07}
    assert metrics["dataset_seed"] == 7 and metrics["baseline_depth"] == "fg.onnx"
    assert metrics["bootstrap"] == {"unit": "instance", "resamples": 200, "level": 0.95,
                                    "seed": 0}
    s = metrics["summary"]
    for row in ("model", "oracle", "baseline_kps"):
        r = s[row]
        assert r["views"] > 0 and np.isfinite(r["chamfer_recon_canon"]), (row, r)
        assert 0 <= r["pose_map"]["30deg_15cm"] <= 100
        # One test instance: every resample is that instance, the interval has no width.
        assert r["instances"] == 1
        v = r["pose_map"]["30deg_15cm"]
        assert r["ci95"]["pose_map"]["30deg_15cm"] == [v, v]
        assert r["ci95"]["chamfer_recon_canon"] == [r["chamfer_recon_canon"]] * 2
    # The Oracle (true depth, our canonicalization) beats a random network, and it beats
    # Baseline-kps, which canonicalises the noisy depth the same way.
    assert s["oracle"]["chamfer_recon_canon"] < s["model"]["chamfer_recon_canon"]
    assert s["oracle"]["chamfer_recon"] < s["baseline_kps"]["chamfer_recon"]
    assert s["oracle"]["multiview_chamfer"] < s["baseline_kps"]["multiview_chamfer"]
    # Each row draws from its own generator: the model's figures are those of a run
    # that measures the model alone.
    assert main(["evaluate", "--model", str(tiny_models["fg"]), "--data", str(rendered["car"]),
                 "--split", "test", "--align-split", "val", "--out", str(tmp_path / "alone"),
                 "--every", "4", "--resamples", "200", "-q"]) == 0
    alone = json.loads((tmp_path / "alone" / "metrics.json").read_text())["summary"]
    assert alone["model"] == s["model"]
    text = (out / "report.md").read_text()
    assert "Chamfer recon+canon" in text and "## Definitions" in text
    assert "Dataset seed (dataset.json generator.seed): 7." in text
    v = s["model"]["pose_map"]["30deg_15cm"]
    assert "| model | " in text and f" {v:.1f} [{v:.1f}, {v:.1f}] " in text
    assert "| baseline_kps | " in text and "Baseline-kps depth: fg.onnx." in text
    for png in ("map_rotation.png", "map_translation.png", "example.png"):
        assert (out / png).stat().st_size > 0
    assert main(["evaluate", "--model", str(tiny_models["stage1"]), "--data",
                 str(rendered["car"]), "--out", str(tmp_path / "r2")]) == 2
    assert "no trained NOCS head" in capsys.readouterr().err
    for args, message in ((["--baseline-kps"], "--baseline-kps: needs --c3dpo"),
                          (["--baseline-depth", "car"], "--baseline-depth: only with"),
                          (["--resamples", "-1"], "--resamples: must be >= 0")):
        assert main(["evaluate", "--model", str(tiny_models["fg"]), "--data",
                     str(rendered["car"]), "--out", str(tmp_path / "r3"), *args]) == 2
        assert message in capsys.readouterr().err


def test_baseline_kps_of_a_model_with_true_depth_is_the_oracle(tiny_models, c3dpo_all, tmp_path,
                                                              capsys, monkeypatch):
    # A "model" that predicts the ground truth: Baseline-kps then canonicalises true depth
    # exactly as the Oracle does, so the two rows agree (up to the frame fit's random
    # pixel samples). With the random network's depth they are far apart (above).
    from draco_cli.cli.app import main
    from draco_cli.maps import Maps
    from draco_cli.runtime import Model

    data, c3 = c3dpo_all
    info = load_dataset(data)
    truth = {}
    for name in info.instances:
        d = load_instance(info, name)
        for v in range(len(d.rgb)):
            truth[d.rgb[v].tobytes()] = Maps(d.depth[v], d.mask[v].astype(np.float32),
                                             d.nocs[v])

    def predict(self, images, focals=None, **kw):
        return [truth[np.rint(im * 255).astype(np.uint8).tobytes()] for im in images]

    monkeypatch.setattr(Model, "predict", predict)
    out = tmp_path / "report"
    # All 3 instances measured (the train split of this view): intervals with a width.
    assert main(["evaluate", "--model", str(tiny_models["fg"]), "--data", str(data),
                 "--split", "train", "--align-split", "val", "--out", str(out), "--every", "6",
                 "--c3dpo", str(c3), "--baseline-kps", "--resamples", "200", "-q"]) == 0, \
        capsys.readouterr().err
    s = json.loads((out / "metrics.json").read_text())["summary"]
    base, oracle = s["baseline_kps"], s["oracle"]
    assert base["views"] == oracle["views"] > 0 and base["instances"] == 3
    for key in ("chamfer_recon_canon", "l1_recon_canon", "multiview_chamfer"):
        assert base[key] == pytest.approx(oracle[key], rel=0.05), key
    # N_depth does not see a depth scale (T_cano normalises it away); the pose does.
    for key in ("rotation_error_median_deg", "translation_error_median_cm"):
        assert base[key] == pytest.approx(oracle[key], rel=0.1, abs=0.2), key
    assert base["pose_map"]["30deg_15cm"] == oracle["pose_map"]["30deg_15cm"]
    assert s["model"]["chamfer_recon_canon"] < 1e-3 < oracle["chamfer_recon_canon"]
    lo, hi = base["ci95"]["chamfer_recon_canon"]
    assert lo < hi and lo <= base["chamfer_recon_canon"] <= hi


def test_supervised_row_is_measured_as_the_model(tiny_models, rendered, tmp_path, capsys):
    # The same graph as the model under a supervised card: the two rows agree exactly
    # (each row has its own generator, seeded alike).
    from draco_cli.cli.app import main

    out = tmp_path / "report"
    assert main(["evaluate", "--model", str(tiny_models["fg"]), "--data", str(rendered["car"]),
                 "--out", str(out), "--every", "4", "--supervised", str(tiny_models["sup"]),
                 "--resamples", "0", "-q"]) == 0, capsys.readouterr().err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["supervised"] == "sup.onnx"
    assert metrics["ransac_threshold"] == {"model": 0.07, "supervised": 0.07}
    model, sup = metrics["summary"]["model"], metrics["summary"]["supervised"]
    assert sup["views"] == model["views"] > 0
    assert sup == model
    text = (out / "report.md").read_text()
    assert "| supervised | " in text and "not DRACO" in text
    assert main(["evaluate", "--model", str(tiny_models["fg"]), "--data", str(rendered["car"]),
                 "--out", str(tmp_path / "r2"), "--supervised", str(tiny_models["fg"])]) == 2
    assert "not a model of `draco train --stage supervised`" in capsys.readouterr().err


def test_progress_counts_both_passes_when_they_read_one_split(tiny_models, rendered):
    from draco_cli.runtime import Model

    info = load_dataset(rendered["car"])
    calls = []
    E.run(Model(str(tiny_models["fg"]), 1), info, "val", "val", every=8, resamples=0,
          progress=lambda done, total: calls.append((done, total)))
    n = len(info.split("val"))
    assert calls[-1] == (2 * n, 2 * n) and all(d <= t for d, t in calls)


def test_one_split_for_both_passes_predicts_each_instance_once(tiny_models, rendered,
                                                                monkeypatch):
    from draco_cli.runtime import Model

    info = load_dataset(rendered["car"])
    net = Model(str(tiny_models["fg"]), 1)
    calls = []
    predict = net.predict
    monkeypatch.setattr(net, "predict", lambda *a, **k: calls.append(1) or predict(*a, **k))
    kept = E.run(net, info, "val", "val", every=8, resamples=0)
    assert len(calls) == len(info.split("val"))
    monkeypatch.setattr(E, "CACHE_BYTES", 0)        # nothing kept: predicted again, same figures
    again = E.run(net, info, "val", "val", every=8, resamples=0)
    assert len(calls) == 3 * len(info.split("val"))
    assert json.dumps(kept.summary, sort_keys=True) == json.dumps(again.summary, sort_keys=True)
