"""The trainer runs, checkpoints, resumes, validates; DDP keeps ranks identical; export parity."""
from __future__ import annotations

import json
import os
import socket

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from draco_cli.train.trainer import TrainConfig, Trainer  # noqa: E402

TINY = {"width": 8, "decoder_width": 8, "nocs_decoder": True}


def cfg(data, out, **kw):
    base = dict(data=str(data), out=str(out), epochs=1, batch_size=2, max_steps=3,
                checkpoint_every=2, net=TINY, val_every_view=12, threads=1,
                compile=False)   # compiling costs ~20 s a trainer; test_speed.py covers it
    base.update(kw)
    return TrainConfig(**base)


def test_few_steps_checkpoint_resume_and_validation(rendered, tmp_path):
    t = Trainer(cfg(rendered["car"], tmp_path / "run"))
    result = t.run()
    assert t.step == 3 and (tmp_path / "run" / "checkpoint.pt").is_file()
    for key in ("val_depth_l1", "val_depth_absrel", "val_mask_iou", "val_photometric"):
        assert np.isfinite(result[key]), key
    # the epoch's mean step time, not the last step's: at least the last step's share of it
    assert result["epoch_sec_per_step"] >= result["train_sec_per_step"] / 3 > 0
    saved = json.loads((tmp_path / "run" / "config.json").read_text())
    assert saved["train"]["max_steps"] == 3 and saved["dataset"]["category"] == "car"
    again = Trainer(cfg(rendered["car"], tmp_path / "run", max_steps=5), resume=True)
    assert again.step == 3
    again.run()
    assert again.step == 5
    # checkpoints go through the project's temp-and-rename: no temporary file is left
    assert not [f.name for f in (tmp_path / "run").iterdir() if f.name.startswith(".")]


def test_training_reads_no_ground_truth(rendered, tmp_path, monkeypatch):
    import draco_cli.train.data as data

    seen = []
    real = data.load_instance

    def spy(info, name, ground_truth=True):
        seen.append(ground_truth)
        return real(info, name, ground_truth=ground_truth)

    monkeypatch.setattr(data, "load_instance", spy)
    t = Trainer(cfg(rendered["car"], tmp_path / "r"))
    n_train = len(t.info.split("train"))
    assert seen[:n_train] == [False] * n_train          # the training split: no depth/NOCS
    assert t.train.depth is None


def test_views_read_in_threads_as_one_by_one(rendered, monkeypatch):
    """ViewStore.load reads instances in threads: the same arrays, in the same order, as
    one thread; a broken instance still fails the load with its DatasetError."""
    import draco_cli.train.data as data
    from draco_cli.dataset import DatasetError, load_dataset

    info = load_dataset(rendered["car"])
    names = info.split("train") + info.split("val")
    many = data.ViewStore.load(info, names, ground_truth=True, views=slice(None, None, 2))
    monkeypatch.setattr(data, "LOAD_THREADS", 1)
    one = data.ViewStore.load(info, names, ground_truth=True, views=slice(None, None, 2))
    for field in ("rgb", "mask", "K", "T_world_cam", "instance", "view", "depth", "nocs"):
        assert np.array_equal(getattr(many, field), getattr(one, field)), field
    monkeypatch.setattr(data, "LOAD_THREADS", 8)
    real = data.load_instance

    def broken(info, name, ground_truth=True):
        if name == names[1]:
            raise DatasetError(f"{name}: damaged")
        return real(info, name, ground_truth=ground_truth)

    monkeypatch.setattr(data, "load_instance", broken)
    with pytest.raises(DatasetError, match="damaged"):
        data.ViewStore.load(info, names)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ddp_worker(rank, world, port, data, out):
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), RANK=str(rank),
                      WORLD_SIZE=str(world), LOCAL_RANK=str(rank))
    t = Trainer(cfg(data, out, max_steps=2, device="cpu"))
    t.run()
    # Parameters, not BatchNorm's running statistics (each rank's own forward
    # updates those after DDP broadcast them).
    torch.save(dict(t.net.named_parameters()), f"{out}/rank{rank}.pt")
    torch.distributed.destroy_process_group()


def test_ddp_two_processes_hold_identical_weights(rendered, tmp_path):
    import torch.multiprocessing as mp

    mp.spawn(_ddp_worker, args=(2, _free_port(), str(rendered["car"]), str(tmp_path)),
             nprocs=2, join=True)
    a = torch.load(tmp_path / "rank0.pt")
    b = torch.load(tmp_path / "rank1.pt")
    init = dict(Trainer(cfg(rendered["car"], tmp_path / "fresh", max_steps=0)).net
                .named_parameters())
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert any(not torch.equal(a[k], init[k]) for k in a)


def test_export_parity_and_card(rendered, tmp_path):
    from draco_cli.files import sha256
    from draco_cli.train.export import export_onnx, parity, write_card
    from draco_cli.train.nets import DracoNet, NetConfig

    net = DracoNet(NetConfig(**TINY)).eval()
    path = tmp_path / "tiny.onnx"
    export_onnx(net, path, (64, 64))
    imgs = np.random.default_rng(0).random((2, 3, 96, 64)).astype(np.float32)  # another size
    diff = parity(net, path, imgs)
    assert max(diff.values()) < 1e-4, diff
    card = json.loads(write_card(path, net, {"train": {"stage": "depth"}, "step": 0},
                                 category="car", input_size=[64, 64]).read_text())
    assert card["sha256"] == sha256(path) and card["outputs"]["nocs"]["trained"] is False


def test_cli_train_and_export_errors(tmp_path, capsys):
    from draco_cli.cli.app import main

    assert main(["train", "--data", str(tmp_path), "--out", str(tmp_path / "r")]) == 2
    assert "dataset.json: file not found" in capsys.readouterr().err
    assert main(["train", "--data", str(tmp_path), "--out", str(tmp_path / "r"),
                 "--resume"]) == 2
    assert "nothing to resume" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "none.pt"), "-o", str(tmp_path / "m.onnx")]) == 2
    err = capsys.readouterr().err
    assert "none.pt: file not found" in err and len(err.strip().splitlines()) == 1


@pytest.fixture(scope="module")
def stage2_inputs(rendered, tmp_path_factory):
    """A tiny stage-1 checkpoint and a tiny C3DPO on the small car render."""
    from draco_cli.train.c3dpo_fit import C3DPOTrainConfig, fit

    d = tmp_path_factory.mktemp("stage2")
    Trainer(cfg(rendered["car"], d / "s1", max_steps=1)).run()
    fit(C3DPOTrainConfig(data=str(rendered["car"]), out=str(d / "c3"), epochs=2, batch_size=16,
                         threads=1, net={"width": 32, "blocks": 1}))
    return d / "s1" / "checkpoint.pt", d / "c3" / "c3dpo.pt"


def test_stage_nocs_only_l_nocs_trains_the_nocs_branch(rendered, tmp_path, stage2_inputs):
    from draco_cli.train.data import make_batch

    init, c3 = stage2_inputs
    t = Trainer(cfg(rendered["car"], tmp_path / "s2", stage="nocs", init=str(init),
                    c3dpo=str(c3), max_steps=2, net={}))
    canon = json.loads((tmp_path / "s2" / "canon.json").read_text())
    assert canon["views"] == len(t.train.rgb) and canon["mode"] == "instance"
    assert t.net.cfg.width == TINY["width"]                       # architecture from --init
    trip = t.trips[:2]
    batch = make_batch(t.train, trip, t.device)
    batch["index"] = torch.from_numpy(trip[:, 0])
    nocs_params = list(t.net.nocs_decoder.parameters()) + list(t.net.nocs_head.parameters())
    others = [p for n, p in t.net.named_parameters() if not n.startswith("nocs_")]

    def grads(loss_fn, params=others, **kw):
        t.opt.zero_grad(set_to_none=True)
        out = t.net(batch["image"], **kw)
        loss_fn(out).backward()
        return ([p.grad is not None and p.grad.abs().sum() > 0 for p in nocs_params],
                [p.grad is not None and p.grad.abs().sum() > 0 for p in params])

    n_nocs, n_other = grads(lambda out: t.nocs_losses(batch, out)["total"])
    assert any(n_nocs) and not any(n_other)          # L_nocs: the NOCS branch only
    encoder = list(t.net.encoder.parameters())
    decoders = [p for n, p in t.net.named_parameters() if n.startswith(("trunk.", "depth_",
                                                                        "mask_"))]
    _, g = grads(lambda out: t.nocs_losses(batch, out)["total"], encoder + decoders,
                 nocs_trains_encoder=True)
    # --nocs-trains-encoder: the encoder gets L_nocs, the depth/mask decoders still do not.
    assert all(g[:len(encoder)]) and not any(g[len(encoder):])
    d_nocs, d_other = grads(lambda out: t.compute_losses(batch, out)["total"])
    assert not any(d_nocs) and any(d_other)          # depth/mask losses: never the NOCS branch
    result = t.run()
    assert np.isfinite(result["val_nocs_error_aligned"])
    assert {"train_nocs_geo", "train_nocs_photometric"} <= set(result)


def test_nocs_only_keeps_encoder_depth_and_mask(rendered, tmp_path, stage2_inputs, capsys):
    from draco_cli.cli.app import main

    init, c3 = stage2_inputs
    run_dir = tmp_path / "s2"
    args = ["train", "--data", str(rendered["car"]), "--stage", "nocs", "--out", str(run_dir),
            "--init", str(init), "--c3dpo", str(c3), "--max-steps", "2", "--threads", "1",
            "--no-compile", "-q", "--lr", "1e-2", "--lr-nocs", "1e-2"]
    assert main(args + ["--nocs-only"]) == 0, capsys.readouterr().err
    before = torch.load(init, map_location="cpu", weights_only=False)["model"]
    after = torch.load(run_dir / "checkpoint.pt", map_location="cpu", weights_only=False)
    assert after["train"]["nocs_only"]
    moved = {k for k, v in after["model"].items()
             if v.is_floating_point() and not torch.equal(v, before[k])}
    assert moved and all(k.startswith("nocs_") for k in moved), sorted(moved)[:3]
    # The same run without the flag moves the depth/mask decoder too (the test can fail).
    assert main(args[:6] + [str(tmp_path / "s2b")] + args[7:]) == 0
    plain = torch.load(tmp_path / "s2b" / "checkpoint.pt", map_location="cpu",
                       weights_only=False)["model"]
    assert not torch.equal(plain["mask_head.weight"], before["mask_head.weight"])
    capsys.readouterr()
    assert main(args[:6] + [str(tmp_path / "s2c")] + args[7:]
                + ["--nocs-only", "--nocs-trains-encoder"]) == 2
    assert "--nocs-only" in capsys.readouterr().err
    assert not (tmp_path / "s2c").exists()


def test_stage_nocs_export_says_nocs_is_trained(rendered, tmp_path, stage2_inputs, capsys,
                                                monkeypatch):
    from draco_cli.cli.app import main

    init, c3 = stage2_inputs
    run_dir = tmp_path / "s2"
    args = ["train", "--data", str(rendered["car"]), "--stage", "nocs", "--out", str(run_dir),
            "--init", str(init), "--c3dpo", str(c3), "--max-steps", "1", "--threads", "1",
            "--no-compile", "-q"]
    assert main(args) == 0, capsys.readouterr().err
    assert main(["export", str(run_dir / "checkpoint.pt"), "-o", str(tmp_path / "m.onnx")]) == 0
    card = json.loads((tmp_path / "m.json").read_text())
    assert card["outputs"]["nocs"]["trained"] is True
    # The mask is calibrated: logits + log(training foreground fraction), in the graph.
    import onnxruntime as ort
    import torch

    from draco_cli.dataset import load_dataset, load_instance
    from draco_cli.train.export import load_checkpoint

    info = load_dataset(rendered["car"])
    frac = np.mean([load_instance(info, n).mask.mean() for n in info.split("train")[::4]])
    offset = card["outputs"]["mask"]["logit_offset"]
    assert np.isclose(offset, np.log(frac)) and offset < 0
    net, _ = load_checkpoint(run_dir / "checkpoint.pt")
    x = np.random.default_rng(1).random((1, 3, 64, 64)).astype(np.float32)
    with torch.no_grad():
        want = torch.sigmoid(net(torch.from_numpy(x))["mask_logits"] + offset).numpy()
    got = ort.InferenceSession(str(tmp_path / "m.onnx")).run(["mask"], {"image": x})[0]
    assert np.abs(got - want).max() < 1e-4
    assert main(["export", str(run_dir / "checkpoint.pt"), "-o", str(tmp_path / "u.onnx"),
                 "--no-calibrate-mask"]) == 0
    assert json.loads((tmp_path / "u.json").read_text())["outputs"]["mask"]["logit_offset"] == 0
    # The card takes an evaluate report of this very graph (the export is byte-reproducible);
    # NaN becomes null; a report of another graph is refused.
    summary = {"model": {"views": 3, "chamfer_recon": 1.5}, "oracle": {"depth_l1": float("nan")}}
    report = {"sha256": card["sha256"], "split": "test", "align_split": "val", "every": 2,
              "summary": summary}
    (tmp_path / "r.json").write_text(json.dumps(report))
    assert main(["export", str(run_dir / "checkpoint.pt"), "-o", str(tmp_path / "m.onnx"),
                 "--metrics", str(tmp_path / "r.json"), "--ransac-threshold", "0.07"]) == 0, \
        capsys.readouterr().err
    card2 = json.loads((tmp_path / "m.json").read_text())
    assert card2["pose"] == {"ransac_threshold": 0.07}
    assert card2["sha256"] == card["sha256"]
    assert card2["metrics"]["evaluate"]["model"]["chamfer_recon"] == 1.5
    assert card2["metrics"]["evaluate"]["oracle"]["depth_l1"] is None
    (tmp_path / "r.json").write_text(json.dumps({**report, "sha256": "0" * 64}))
    assert main(["export", str(run_dir / "checkpoint.pt"), "-o", str(tmp_path / "m.onnx"),
                 "--metrics", str(tmp_path / "r.json")]) == 2
    assert "measured on another graph" in capsys.readouterr().err
    assert main(["export", str(run_dir / "checkpoint.pt"), "-o", str(tmp_path / "m.onnx"),
                 "--ransac-threshold", "3"]) == 2
    # --depth-calibration on a checkpoint: one step of training poses nothing consistently,
    # so the fit fails and neither file is left; a fit that succeeds lands in the card.
    capsys.readouterr()
    dc = ["export", str(run_dir / "checkpoint.pt"), "-o", str(tmp_path / "d.onnx"),
          "--depth-calibration", str(rendered["car"])]
    assert main(dc) == 2
    assert "--depth-calibration" in capsys.readouterr().err.strip().splitlines()[-1]
    assert not (tmp_path / "d.onnx").exists() and not (tmp_path / "d.json").exists()
    import draco_cli.depth_calibration as calibration

    monkeypatch.setattr(calibration, "fit_depth_scale",
                        lambda *a, **k: {"scale": 0.95, "interquartile": [0.9, 1.0],
                                         "instances": 2})
    assert main(dc) == 0, capsys.readouterr().err
    assert json.loads((tmp_path / "d.json").read_text())["depth_calibration"]["scale"] == 0.95
    # The documented frame folded into the graph: ONNX Runtime equals torch + the map.
    assert main(["export", str(run_dir / "checkpoint.pt"), "-o", str(tmp_path / "f.onnx"),
                 "--frame-data", str(rendered["car"])]) == 0
    card = json.loads((tmp_path / "f.json").read_text())
    frame = card["outputs"]["nocs"]["frame"]
    assert np.asarray(frame["A"]).shape == (3, 3) and frame["fitted_on"].endswith(":val")
    assert max(card["parity_max_abs"].values()) < 1e-4
    assert main(["export", str(init), "-o", str(tmp_path / "g.onnx"), "--frame-data",
                 str(rendered["car"])]) == 2
    assert "needs a checkpoint with a trained NOCS" in capsys.readouterr().err
    no_init = [a for a in args if a not in ("--init", str(init))]
    assert main(no_init) == 2
    assert "--init: stage nocs needs it" in capsys.readouterr().err


def test_stage_supervised_learns_from_ground_truth_nocs(rendered, tmp_path, stage2_inputs,
                                                        capsys):
    """The baseline: GT NOCS (never GT depth) in the batch, a fresh NOCS branch whatever the
    init holds, an L1 that falls on a batch it sees again, a card that says what it is."""
    from draco_cli.cli.app import main

    init, _ = stage2_inputs
    state = torch.load(init, weights_only=False)
    # An init with a "trained" NOCS branch: the baseline must not start from it.
    state["model"] = {k: v + 1 if k.startswith("nocs_") and v.is_floating_point() else v
                      for k, v in state["model"].items()}
    torch.save(state, tmp_path / "init.pt")
    t = Trainer(cfg(rendered["car"], tmp_path / "sup", stage="supervised",
                    init=str(tmp_path / "init.pt"), max_steps=2, net={}))
    assert t.train.nocs is not None and t.train.depth is None
    own = t.net.state_dict()
    for k, v in state["model"].items():
        if v.is_floating_point() and not k.endswith("num_batches_tracked"):
            assert torch.equal(own[k], v) != k.startswith("nocs_"), k
    batch = t.make_batch(t.trips[:2])
    assert batch["nocs_gt"].shape == batch["image"].shape
    first = t.train_step(batch)["nocs_l1"]
    for _ in range(15):
        last = t.train_step(batch)["nocs_l1"]
    assert last < 0.8 * first
    run_dir = tmp_path / "cli"
    args = ["train", "--data", str(rendered["car"]), "--stage", "supervised", "--out",
            str(run_dir), "--init", str(init), "--max-steps", "1", "--threads", "1",
            "--no-compile", "-q"]
    assert main(args) == 0, capsys.readouterr().err
    assert "val_nocs_error_aligned" in json.loads(capsys.readouterr().out.strip())
    assert main(["export", str(run_dir / "checkpoint.pt"), "-o", str(tmp_path / "s.onnx"),
                 "--frame-data", str(rendered["car"])]) == 0
    card = json.loads((tmp_path / "s.json").read_text())
    assert card["outputs"]["nocs"]["trained"] is True
    assert "ground-truth NOCS" in card["outputs"]["nocs"]["note"]
    assert main([a for a in args if a not in ("--init", str(init))]) == 2
    assert "--init: stage supervised needs it" in capsys.readouterr().err


def test_export_parity_is_held_to_each_outputs_range(tmp_path, monkeypatch):
    import typer

    import draco_cli.train.export as export
    from draco_cli.cli.export import _export_checked
    from draco_cli.train.nets import DracoNet, NetConfig

    net = DracoNet(NetConfig(**TINY, depth_range=(0.4, 8.0))).eval()
    out = tmp_path / "m.onnx"
    for diff, ok in (({"depth": 7e-4, "mask": 1e-5, "nocs": 1e-5}, True),    # 0.9e-4 of 7.6
                     ({"depth": 9e-4, "mask": 1e-5, "nocs": 1e-5}, False),
                     ({"depth": 1e-5, "mask": 2e-4, "nocs": 1e-5}, False)):
        monkeypatch.setattr(export, "parity", lambda *a, d=diff: d)
        if ok:
            assert _export_checked(net, out, (32, 32), None, 0.0) == diff and out.is_file()
        else:
            with pytest.raises(typer.Exit):
                _export_checked(net, out, (32, 32), None, 0.0)
            assert not out.exists()


def test_order_seed_changes_the_data_order_but_not_the_init(rendered, tmp_path):
    """--order-seed: the same fresh weights as --seed alone, other batches; its default
    (None) is --seed itself, step for step."""
    def run(name, **kw):
        t = Trainer(cfg(rendered["car"], tmp_path / name, max_steps=2, **kw))
        start = {k: v.clone() for k, v in t.net.state_dict().items()}
        t.run()
        return start, t.net.state_dict()

    start0, end0 = run("a", seed=0)
    start_default, end_default = run("b", seed=0, order_seed=0)
    start1, end1 = run("c", seed=0, order_seed=1)
    for k in start0:
        assert torch.equal(start0[k], start1[k]), k
        assert torch.equal(end0[k], end_default[k]), k
    assert any(not torch.equal(end0[k], end1[k]) for k in end0 if end0[k].is_floating_point())
