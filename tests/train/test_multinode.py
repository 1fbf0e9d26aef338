"""Training on several machines: two torchrun launchers as two nodes meeting through the
c10d rendezvous (both on this machine), and the per-rank batches that keep ranks in step."""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torch.distributed.run")      # what the torchrun script runs

import draco_cli  # noqa: E402
from draco_cli.train.trainer import TrainConfig, Trainer, rank_batches  # noqa: E402

TIMEOUT = 180     # seconds for both launchers; the whole test takes 25-40 s on 2 busy cores


def test_rank_batches_give_every_rank_the_same_steps():
    # Known answer: 5 triplets on 2 ranks, batch 1; the 5th of the permutation is dropped
    # (the old shards were [4, 3, 2] and [0, 1]: rank 1 ran dry before the epoch ended).
    perm = np.array([4, 0, 3, 1, 2])
    assert [b.tolist() for b in rank_batches(perm, 0, 2, 1)] == [[4], [3]]
    assert [b.tolist() for b in rank_batches(perm, 1, 2, 1)] == [[0], [1]]
    for n in range(1, 30):
        perm = np.random.default_rng(n).permutation(n)
        for world in range(1, min(n, 4) + 1):
            for bs in (1, 2, 3, 8):
                ranks = [rank_batches(perm, r, world, bs) for r in range(world)]
                assert len({len(b) for b in ranks}) == 1, (n, world, bs)
                seen = np.concatenate([np.concatenate(b) for b in ranks])
                assert len(set(seen.tolist())) == len(seen) == n // world * world
    # One process: the whole permutation in order, as before (single-process runs unchanged).
    perm = np.random.default_rng(0).permutation(11)
    assert np.array_equal(np.concatenate(rank_batches(perm, 0, 1, 4)), perm)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _reference_worker(rank, port, train, out):
    """One rank of the same run through the env:// path that test_trainer.py tests."""
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), RANK=str(rank),
                      WORLD_SIZE="2", LOCAL_RANK=str(rank))
    t = Trainer(TrainConfig(**{**train, "out": out}))
    t.run()
    torch.save(dict(t.net.named_parameters()), f"{out}/rank{rank}.pt")
    torch.distributed.destroy_process_group()


def test_two_torchrun_nodes_train_one_model(rendered, tmp_path):
    import torch.multiprocessing as mp

    port = _free_port()
    env = dict(os.environ)
    # The launchers' workers import the draco_cli under test, not another installed one.
    env["PYTHONPATH"] = os.pathsep.join(
        [str(Path(draco_cli.__file__).parents[1])] + [p for p in [env.get("PYTHONPATH")] if p])
    # What a user types on each of two machines (torchrun = python -m torch.distributed.run);
    # each "machine" has its own folder, as its own disk, and the same relative --out.
    command = [sys.executable, "-m", "torch.distributed.run", "--nnodes", "2",
               "--nproc-per-node", "1", "--rdzv-backend", "c10d",
               "--rdzv-endpoint", f"127.0.0.1:{port}", "--rdzv-id", f"draco-test-{port}",
               "-m", "draco_cli", "train", "--data", str(rendered["car"]), "--out", "run",
               "--max-steps", "2", "--batch-size", "2", "--width", "8", "--threads", "1",
               "--no-compile", "-q"]
    nodes = [tmp_path / "node0", tmp_path / "node1"]
    procs, results = [], []
    try:
        for d in nodes:
            d.mkdir()
            # Own session: a timeout kills the launcher's workers with it.
            procs.append(subprocess.Popen(command, cwd=d, env=env, stdout=subprocess.PIPE,
                                          stderr=subprocess.PIPE, text=True,
                                          start_new_session=True))
        deadline = time.monotonic() + TIMEOUT
        for p in procs:
            out, err = p.communicate(timeout=max(deadline - time.monotonic(), 1))
            results.append((p.returncode, out, err))
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
    for code, _, err in results:
        assert code == 0, err[-3000:]
    # Rank 0 (the rendezvous picks which node) alone prints the result and writes the run;
    # the other machine's folder stays empty.
    written = [k for k, d in enumerate(nodes) if (d / "run").exists()]
    assert len(written) == 1, written
    rank0 = written[0]
    assert list(nodes[1 - rank0].iterdir()) == []
    assert results[1 - rank0][1].strip() == ""
    assert json.loads(results[rank0][1])["step"] == 2
    run = nodes[rank0] / "run"
    assert sorted(p.name for p in run.iterdir()) == ["checkpoint.pt", "config.json",
                                                      "metrics.jsonl"]
    assert json.loads((run / "config.json").read_text())["runtime"]["world_size"] == 2
    ckpt = torch.load(run / "checkpoint.pt", map_location="cpu", weights_only=False)
    assert ckpt["step"] == 2
    # The same run (its own saved config) as two ranks of one machine: both ranks hold the
    # same parameters, and so does the two nodes' checkpoint, bit for bit (gloo's sum of
    # two gradients is exact either way round), BatchNorm's statistics included.
    ref_dir = tmp_path / "ref"
    mp.spawn(_reference_worker, args=(_free_port(), ckpt["train"], str(ref_dir)),
             nprocs=2, join=True)
    a, b = (torch.load(ref_dir / f"rank{r}.pt") for r in (0, 1))
    assert all(torch.equal(a[k], b[k]) for k in a)
    ref = torch.load(ref_dir / "checkpoint.pt", map_location="cpu", weights_only=False)
    assert ref["model"].keys() == ckpt["model"].keys()
    differ = [k for k in ref["model"] if not torch.equal(ref["model"][k], ckpt["model"][k])]
    assert not differ, differ[:5]
