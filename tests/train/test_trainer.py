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
                checkpoint_every=2, net=TINY, val_every_view=12, threads=1)
    base.update(kw)
    return TrainConfig(**base)


def test_few_steps_checkpoint_resume_and_validation(rendered, tmp_path):
    t = Trainer(cfg(rendered["car"], tmp_path / "run"))
    result = t.run()
    assert t.step == 3 and (tmp_path / "run" / "checkpoint.pt").is_file()
    for key in ("val_depth_l1", "val_depth_absrel", "val_mask_iou", "val_photometric"):
        assert np.isfinite(result[key]), key
    saved = json.loads((tmp_path / "run" / "config.json").read_text())
    assert saved["train"]["max_steps"] == 3 and saved["dataset"]["category"] == "car"
    again = Trainer(cfg(rendered["car"], tmp_path / "run", max_steps=5), resume=True)
    assert again.step == 3
    again.run()
    assert again.step == 5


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
    from draco_cli.train.export import export_onnx, parity, sha256, write_card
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
