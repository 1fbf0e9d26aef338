"""Depth for the reference camera: views with their own field of view scale it by fx / fx_ref."""
from __future__ import annotations

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from draco_cli.dataset import load_dataset  # noqa: E402
from draco_cli.synth.generate import RenderSettings, render_dataset  # noqa: E402
from draco_cli.train.trainer import TrainConfig, Trainer  # noqa: E402


@pytest.fixture(scope="module")
def framed(tmp_path_factory):
    root = tmp_path_factory.mktemp("framed") / "data"
    render_dataset(RenderSettings("car", 3, 4, 48, 40, seed=31, randomize=("framing",)), root)
    return root


def test_reference_focal_is_dataset_K(framed):
    info = load_dataset(framed)
    K = np.asarray(json.loads((framed / "dataset.json").read_text())["K"])
    assert info.reference_focal == pytest.approx(K[0, 0])
    # Each instance has its own camera, none of them the reference.
    fx = {json.loads((framed / n / "cameras.json").read_text())["K"][0][0] for n in info.instances}
    assert len(fx) == 3 and info.reference_focal not in fx


def test_trainer_scales_depth_by_the_focal_ratio(framed, tmp_path):
    t = Trainer(TrainConfig(data=str(framed), out=str(tmp_path / "r"), max_steps=1,
                            batch_size=2, threads=1, net={"width": 8, "decoder_width": 8},
                            compile=False))
    K = torch.tensor([[[2 * t.f_ref, 0, 20], [0, 2 * t.f_ref, 20], [0, 0, 1]],
                      [[0.5 * t.f_ref, 0, 20], [0, 0.5 * t.f_ref, 20], [0, 0, 1]]])
    assert t.focal_ratio(K).flatten().tolist() == pytest.approx([2.0, 0.5])
    # One step runs on views whose cameras differ from the reference.
    res = t.run()
    assert np.isfinite(res["train_total"])
