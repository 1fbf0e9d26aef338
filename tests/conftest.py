"""Shared fixtures: small rendered datasets (a few seconds on 2 cores)."""
from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from pathlib import Path

import pytest

from draco_cli.synth.generate import RenderSettings, render_dataset

# ONNX Runtime's optimised graphs (draco_cli.graphcache) go to a folder of this test
# session, not the user's ~/.cache; the CLI's subprocesses inherit it.
os.environ["DRACO_CACHE_DIR"] = tempfile.mkdtemp(prefix="draco-test-graphs-")
atexit.register(shutil.rmtree, os.environ["DRACO_CACHE_DIR"], True)

# The first generator (no domain randomization): most tests read its centred,
# fully visible views; tests/synth/test_randomize.py renders the randomized one.
SMALL = {"car": RenderSettings("car", 3, 24, 96, 80, seed=7, randomize=()),
         "airplane": RenderSettings("airplane", 3, 24, 96, 80, seed=7, randomize=())}


@pytest.fixture(scope="session")
def rendered(tmp_path_factory) -> dict[str, Path]:
    """{category: dataset root} rendered once per test session."""
    roots = {}
    for cat, settings in SMALL.items():
        root = tmp_path_factory.mktemp(f"ds-{cat}") / "data"
        render_dataset(settings, root, workers=1)
        roots[cat] = root
    return roots


@pytest.fixture(scope="session")
def tiny_models(tmp_path_factory):
    """The same tiny random net, cards saying what is trained: "stage1", "full", and
    "fg", a full one whose mask head says foreground everywhere (so pose and fuse
    from photos always have object pixels); "sup": fg's graph with a card of the
    supervised baseline."""
    torch = pytest.importorskip("torch")
    from draco_cli.train.export import export_onnx, write_card
    from draco_cli.train.nets import DracoNet, NetConfig

    torch.manual_seed(0)
    net = DracoNet(NetConfig(width=8, decoder_width=8)).eval()
    d = tmp_path_factory.mktemp("models")
    paths = {}
    for name, stage in (("stage1", "depth"), ("full", "nocs"), ("fg", "nocs"),
                        ("sup", "supervised")):
        if name == "fg":
            with torch.no_grad():
                net.mask_head.bias.fill_(8.0)
        p = d / f"{name}.onnx"
        export_onnx(net, p, (64, 64))
        write_card(p, net, {"train": {"stage": stage}, "step": 0}, category="car",
                   input_size=[64, 64], intrinsics=[[70.0, 0, 31.5], [0, 70.0, 31.5], [0, 0, 1]],
                   pose={"ransac_threshold": 0.07} if name in ("fg", "sup") else {})
        paths[name] = p
    return paths
