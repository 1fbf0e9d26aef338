"""Training for the isolating pass: inputs greyed outside a perturbed training mask
(draco_cli.train.data.isolation_inputs, draco train --isolate)."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

torch = pytest.importorskip("torch")

from draco_cli.conventions import ISOLATION_GREY  # noqa: E402
from draco_cli.train.data import isolation_inputs  # noqa: E402
from draco_cli.train.trainer import TrainConfig, Trainer  # noqa: E402


def _scene(seed: int, b: int = 6, size: int = 48):
    rng = np.random.default_rng(seed)
    images = torch.from_numpy(rng.uniform(0, 1, (b, 3, size, size)).astype(np.float32))
    masks = torch.zeros(b, 1, size, size)
    for k in range(b):
        y, x = rng.integers(4, size // 2, 2)
        h, w = rng.integers(4, size // 2, 2)
        masks[k, 0, y:y + h, x:x + w] = 1
    return images, masks


@given(st.integers(0, 2**31 - 1))
@settings(max_examples=25, deadline=None)
def test_greyed_inputs_keep_the_object_and_grey_only_the_background(seed):
    images, masks = _scene(seed)
    out = isolation_inputs(images, masks, torch.Generator().manual_seed(seed), 1.0)
    changed = (out != images).any(1)
    obj = masks[:, 0] > 0.5
    assert not (changed & obj).any()                               # the object stays whole
    assert torch.all(out.permute(0, 2, 3, 1)[changed] == ISOLATION_GREY)
    far = torch.nn.functional.max_pool2d(masks, 15, 1, 7)[:, 0] < 0.5
    # beyond the widest widening, all is grey but what a joined region keeps
    assert changed[far].float().mean() > 0.5


def test_the_share_picks_samples_and_the_generator_repeats():
    images, masks = _scene(0, b=64)
    none = isolation_inputs(images, masks, torch.Generator().manual_seed(1), 0.0)
    assert torch.equal(none, images)
    a = isolation_inputs(images, masks, torch.Generator().manual_seed(1), 0.5)
    b = isolation_inputs(images, masks, torch.Generator().manual_seed(1), 0.5)
    assert torch.equal(a, b)
    greyed = (a != images).flatten(1).any(1)
    assert 16 <= int(greyed.sum()) <= 48
    # some greyed samples keep a region the first pass joined to the object (a column or
    # a block): more of them is kept than the widest widening of the mask reaches
    widest = torch.nn.functional.max_pool2d(masks, 15, 1, 7)[:, 0] > 0.5
    kept = ~(a != images).any(1)
    assert (kept & ~widest).flatten(1).any(1)[greyed].any()


def test_trainer_feeds_the_network_the_greyed_input_and_the_losses_the_render(
        rendered, tmp_path, monkeypatch):
    tiny = {"width": 8, "decoder_width": 8, "nocs_decoder": True}
    t = Trainer(TrainConfig(data=str(rendered["car"]), out=str(tmp_path / "r"), epochs=1,
                            batch_size=4, max_steps=1, net=tiny, threads=1, compile=False,
                            isolate=1.0))
    batch = t.make_batch(t.trips[:4])
    assert (batch["input"] == ISOLATION_GREY).any() and not torch.equal(batch["input"],
                                                                         batch["image"])
    seen = []
    forward = t.model.forward

    def spy(x, **kw):
        seen.append(x)
        return forward(x, **kw)
    monkeypatch.setattr(t.model, "forward", spy)
    losses_seen = []
    compute = t._losses

    def losses(b, out):
        losses_seen.append(b["image"])
        return compute(b, out)
    t._losses = losses
    t.process_batch(batch)
    assert torch.equal(seen[0], batch["input"]) and losses_seen[0] is batch["image"]
    plain = Trainer(TrainConfig(data=str(rendered["car"]), out=str(tmp_path / "p"), epochs=1,
                                batch_size=4, max_steps=1, net=tiny, threads=1,
                                compile=False))
    assert "input" not in plain.make_batch(plain.trips[:4])


def test_cli_refuses_a_share_outside_0_to_1(tmp_path, capsys):
    from draco_cli.cli.app import main

    for flag in ("--isolate", "--isolate-spread", "--isolate-joined"):
        assert main(["train", "--data", str(tmp_path), "--out", str(tmp_path / "r"),
                     flag, "1.5"]) == 2
        err = capsys.readouterr().err
        assert f"{flag}: must be at most 1, got 1.5" in err and len(err.strip().splitlines()) == 1


def test_spread_and_joined_shape_what_is_kept():
    images, masks = _scene(4, b=64)
    kept = {}
    for spread, joined in ((0.0, 0.0), (0.25, 0.0), (0.0, 1.0)):
        out = isolation_inputs(images, masks, torch.Generator().manual_seed(2), 1.0,
                               spread, joined)
        kept[spread, joined] = ~(out != images).any(1)
    obj = masks[:, 0] > 0.5
    assert torch.equal(kept[0.0, 0.0], obj | ~(images != ISOLATION_GREY).any(1))
    assert kept[0.25, 0.0].sum() > 1.5 * kept[0.0, 0.0].sum()
    assert kept[0.0, 1.0].sum() > kept[0.0, 0.0].sum()


def test_isolate_source_init_greys_outside_the_frozen_init_networks_foreground(
        rendered, tmp_path):
    tiny = {"width": 8, "decoder_width": 8, "nocs_decoder": True}
    base = dict(data=str(rendered["car"]), epochs=1, batch_size=4, max_steps=1, net=tiny,
                threads=1, compile=False)
    Trainer(TrainConfig(out=str(tmp_path / "s1"), **base)).run()
    t = Trainer(TrainConfig(out=str(tmp_path / "r"), init=str(tmp_path / "s1" /
                                                                "checkpoint.pt"),
                            isolate=1.0, isolate_spread=0.0, isolate_source="init", **base))
    batch = t.make_batch(t.trips[:4])
    first = t.first_foreground(batch["image"]) > 0.5
    kept = ~(batch["input"] != batch["image"]).any(1, keepdim=True)
    assert torch.equal(kept | ~first, torch.ones_like(kept))      # the first pass's, all kept
    assert not any(p.requires_grad for p in t.first_pass.parameters())
    before = [p.clone() for p in t.first_pass.parameters()]
    t.train_step(batch)
    assert all(torch.equal(a, b) for a, b in zip(before, t.first_pass.parameters()))
    with pytest.raises(ValueError, match="needs an --init"):
        Trainer(TrainConfig(out=str(tmp_path / "x"), isolate=1.0, isolate_source="init",
                            **base))
