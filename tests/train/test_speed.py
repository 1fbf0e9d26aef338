"""The trainer's speed options (issue 12 item 5) change nothing beyond rounding: bf16
autocast, channels_last, compiled losses, the box-filter SSIM, fused heads, prefetching."""
from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
import torch.nn.functional as F  # noqa: E402

from draco_cli.train import losses as L  # noqa: E402
from draco_cli.train.nets import DracoNet, NetConfig  # noqa: E402
from draco_cli.train.trainer import TrainConfig, Trainer, resolve_precision  # noqa: E402

TINY = {"width": 8, "decoder_width": 8, "nocs_decoder": True}


def cfg(data, out, **kw):
    base = dict(data=str(data), out=str(out), epochs=1, batch_size=4, max_steps=2,
                checkpoint_every=10 ** 6, net=TINY, val_every_view=12, threads=1,
                compile=False)
    base.update(kw)
    return TrainConfig(**base)


def _grads(t: Trainer, batch: dict) -> tuple[dict, torch.Tensor]:
    t.opt.zero_grad(set_to_none=True)
    losses = t.process_batch(batch)
    losses["total"].backward()
    g = torch.cat([p.grad.flatten() for p in t.net.parameters() if p.grad is not None])
    return {k: float(v.detach()) for k, v in losses.items()}, g


def test_bf16_step_is_finite_and_close_to_fp32(rendered, tmp_path):
    runs = {p: Trainer(cfg(rendered["car"], tmp_path / p, precision=p)) for p in ("fp32", "bf16")}
    a, b = runs["fp32"], runs["bf16"]
    b.net.load_state_dict(a.net.state_dict())
    assert all(torch.equal(x, y) for x, y in zip(a.net.state_dict().values(),
                                                  b.net.state_dict().values()))
    batch = a.make_batch(a.trips[:4])
    with b.autocast():
        out = b.net(batch["image"])
    # The heads run in float32 under autocast: depth drives the warps.
    assert all(v.dtype == torch.float32 for v in out.values())
    la, ga = _grads(a, batch)
    lb, gb = _grads(b, batch)
    assert all(np.isfinite(v) for v in lb.values()) and torch.isfinite(gb).all()
    for k in la:
        assert abs(lb[k] - la[k]) <= 0.03 * abs(la[k]) + 1e-4, (k, la[k], lb[k])
    cos = float(F.cosine_similarity(ga, gb, dim=0))
    assert cos > 0.95, cos    # 0.97 for this tiny random net; training curves: RESULTS.md
    assert resolve_precision("fp32", torch.device("cpu")) == "fp32"
    with pytest.raises(ValueError, match="precision"):
        resolve_precision("fp16", torch.device("cpu"))


def test_compiled_losses_equal_eager(rendered, tmp_path):
    t = Trainer(cfg(rendered["car"], tmp_path / "c", compile=True, precision="fp32"))
    batch = t.make_batch(t.trips[:4])
    out = t.net(batch["image"], with_nocs=False)
    eager = t.compute_losses(batch, out)
    compiled = t._losses(batch, out)
    for k in eager:
        assert torch.allclose(eager[k], compiled[k], rtol=1e-4, atol=1e-6), k
    g1 = torch.autograd.grad(eager["total"], out["depth"], retain_graph=True)[0]
    g2 = torch.autograd.grad(compiled["total"], out["depth"])[0]
    assert torch.allclose(g1, g2, rtol=1e-3, atol=1e-8)


def test_box3_ssim_equals_avg_pool():
    x = torch.rand(2, 3, 20, 17, dtype=torch.float64, requires_grad=True)
    assert torch.allclose(L.box3(x), F.avg_pool2d(x, 3, 1))
    g = torch.rand(2, 3, 18, 15, dtype=torch.float64)
    want = torch.autograd.grad(F.avg_pool2d(x, 3, 1), x, g)[0]
    assert torch.allclose(torch.autograd.grad(L.box3(x), x, g)[0], want)
    assert torch.autograd.gradcheck(L.box3, (x[:1, :1, :6, :7].detach().requires_grad_(),))


def test_fused_heads_and_channels_last_keep_the_outputs():
    torch.manual_seed(0)
    net = DracoNet(NetConfig(**TINY)).train()
    x = torch.rand(2, 3, 64, 64)
    fused = net(x)
    separate = {}
    orig = DracoNet._heads
    try:
        DracoNet._heads = lambda self, y, heads: [h(y) for h in heads]
        separate = net(x)
    finally:
        DracoNet._heads = orig
    assert all(torch.equal(fused[k], separate[k]) for k in fused)
    cl = DracoNet(NetConfig(**TINY)).train()
    cl.load_state_dict(net.state_dict())
    cl.to(memory_format=torch.channels_last)
    out = cl(x.contiguous(memory_format=torch.channels_last))
    assert all(torch.allclose(out[k], fused[k], atol=1e-5) for k in fused)
    norm = cl.trunk.final.convs[1]
    y = norm(torch.rand(2, 8, 16, 16).contiguous(memory_format=torch.channels_last))
    assert y.is_contiguous(memory_format=torch.channels_last) and not y.is_contiguous()
    assert list(dict(net.named_parameters())) == list(dict(cl.named_parameters()))


def test_prefetch_gives_the_same_batches(rendered, tmp_path):
    a = Trainer(cfg(rendered["car"], tmp_path / "a", prefetch=False))
    b = Trainer(cfg(rendered["car"], tmp_path / "b", prefetch=True))
    trips = [a.trips[i:i + 4] for i in (0, 8, 16)]
    for x, y in zip(a._batches(trips), b._batches(trips)):
        assert all(torch.equal(x[k], y[k]) for k in x)


def test_bf16_channels_last_checkpoint_resumes_and_exports_fp32(rendered, tmp_path):
    import onnx

    from draco_cli.train.export import export_onnx, load_checkpoint, parity

    run = tmp_path / "run"
    t = Trainer(cfg(rendered["car"], run, precision="bf16", channels_last=True))
    t.run()
    state = torch.load(run / "checkpoint.pt", weights_only=False)
    assert all(v.is_contiguous() for v in state["model"].values())
    assert all(v.dtype in (torch.float32, torch.int64) for v in state["model"].values())
    again = Trainer(cfg(rendered["car"], run, max_steps=3, precision="bf16"), resume=True)
    assert again.step == 2
    again.run()
    assert again.step == 3
    net, _ = load_checkpoint(run / "checkpoint.pt")
    path = tmp_path / "m.onnx"
    export_onnx(net, path, (64, 64))
    graph = onnx.load(str(path)).graph
    assert {v.type.tensor_type.elem_type for v in list(graph.input) + list(graph.output)} \
        == {onnx.TensorProto.FLOAT}
    assert all(i.data_type == onnx.TensorProto.FLOAT for i in graph.initializer
               if i.data_type in (onnx.TensorProto.BFLOAT16, onnx.TensorProto.FLOAT16,
                                  onnx.TensorProto.FLOAT))
    imgs = np.random.default_rng(0).random((1, 3, 64, 64)).astype(np.float32)
    assert max(parity(net, path, imgs).values()) < 1e-4


def test_perceptual_shares_the_targets_features():
    vgg = L.VGG16Features(seed=0)
    pred = torch.rand(2, 3, 32, 32, requires_grad=True)
    target, mask = torch.rand(2, 3, 32, 32), (torch.rand(2, 1, 32, 32) > 0.3).float()
    a = L.perceptual(vgg, pred, target, mask)
    b = L.perceptual(vgg, pred, target, mask, vgg(target))
    assert torch.equal(a, b)


def test_perceptual_step_runs(rendered, tmp_path):
    t = Trainer(cfg(rendered["car"], tmp_path / "p", w_perceptual=0.1, max_steps=1))
    last = t.train_step(t.make_batch(t.trips[:2]))
    assert np.isfinite(last["perceptual"]) and last["perceptual"] > 0
