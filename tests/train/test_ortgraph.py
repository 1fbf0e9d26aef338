"""The ONNX Runtime rewrites keep the outputs, the FLOP count is the network's, and the INT8
export (`draco export --int8`) loads and runs through draco's runtime close to the float
model."""
from __future__ import annotations

import json
from collections import Counter

import numpy as np
import pytest

from clitools import one_line, run  # noqa: E402

torch = pytest.importorskip("torch")
onnx = pytest.importorskip("onnx")


def _net(seed=0):
    from draco_cli.train.nets import DracoNet, NetConfig

    torch.manual_seed(seed)
    return DracoNet(NetConfig(width=8, decoder_width=8)).eval()


def _ort(path, x):
    import onnxruntime as ort

    return ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).run(
        ["depth", "mask", "nocs"], {"image": x})


@pytest.mark.parametrize("size", [(64, 64), (48, 40)])
def test_optimized_graph_keeps_the_outputs(tmp_path, size):
    from draco_cli.train.export import export_onnx, parity
    from draco_cli.train.ortgraph import applied

    net = _net()
    export_onnx(net, tmp_path / "plain.onnx", size, mask_offset=-1.5, optimize=False)
    export_onnx(net, tmp_path / "opt.onnx", size, mask_offset=-1.5)
    ops = Counter(n.op_type for n in onnx.load(str(tmp_path / "opt.onnx")).graph.node)
    plain = Counter(n.op_type for n in onnx.load(str(tmp_path / "plain.onnx")).graph.node)
    assert ops["Elu"] == 0 and plain["Elu"] == 20 and ops["Split"] >= 1
    assert ops["Conv"] < plain["Conv"]                    # sibling heads / projections merged
    multiple = size[0] % 32 == 0 and size[1] % 32 == 0
    assert ("resize" in applied(size)) == multiple
    assert (ops["Shape"] == 0) == multiple                # sizes became constant scales
    x = np.random.default_rng(0).random((2, 3, size[1], size[0])).astype(np.float32)
    for a, b in zip(_ort(tmp_path / "plain.onnx", x), _ort(tmp_path / "opt.onnx", x)):
        assert np.abs(a - b).max() < 1e-5
    assert max(parity(net, tmp_path / "opt.onnx", x, mask_offset=-1.5).values()) < 1e-4


def test_conv_flops_counts_the_networks_convolutions(tmp_path):
    from draco_cli.train.export import export_onnx
    from draco_cli.train.ortgraph import conv_flops

    net = _net()
    counted = []

    def hook(m, inp, out):
        kh, kw = m.kernel_size
        counted.append(2 * out.numel() * m.in_channels // m.groups * kh * kw)

    for m in net.modules():
        if isinstance(m, torch.nn.Conv2d):
            m.register_forward_hook(hook)
    with torch.no_grad():
        net(torch.zeros(1, 3, 64, 96))
    want = list(counted)                     # before the export's tracing runs the hooks again
    export_onnx(net, tmp_path / "plain.onnx", (96, 64), optimize=False)
    export_onnx(net, tmp_path / "opt.onnx", (96, 64))
    flops, convs = conv_flops(tmp_path / "plain.onnx", (96, 64))
    assert (flops, convs) == (sum(want), len(want))
    assert conv_flops(tmp_path / "opt.onnx", (96, 64))[0] == sum(want)   # merging keeps them
    assert conv_flops(tmp_path / "opt.onnx", (96, 64), batch=2)[0] == 2 * sum(want)


def test_int8_export_runs_close_to_the_float_model(tiny_models, rendered, tmp_path, capsys):
    from draco_cli.files import read_photo
    from draco_cli.runtime import Model
    from draco_cli.train.ortgraph import conv_flops

    src = tiny_models["full"]
    out = tmp_path / "q.onnx"
    code, stdout, err = run(["export", src, "-o", out, "--int8", "--calib-data",
                             rendered["car"]], capsys)
    assert code == 0, err
    assert "INT8" in stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["q.json", "q.onnx"]   # no scratch left
    card = json.loads(out.with_suffix(".json").read_text())
    q = card["quantization"]
    assert q["format"] == "QDQ" and q["convolutions_quantized"] > 40
    assert q["float_model"]["file"] == src.name and len(q["kept_float"]) == 3
    assert q["difference_from_float"]["images"] > 0
    graph = onnx.load(str(out)).graph
    ops = Counter(n.op_type for n in graph.node)
    assert ops["QuantizeLinear"] > 0 and ops["DequantizeLinear"] > 0
    # Weights on a 7-bit range: uint8 x int8 pair sums cannot saturate on CPUs without VNNI.
    weights = [onnx.numpy_helper.to_array(t) for t in graph.initializer
               if t.data_type == onnx.TensorProto.INT8 and len(t.dims) == 4]
    assert weights and all(-64 <= w.min() and w.max() <= 64 for w in weights)
    assert "7-bit" in q["weights"]
    assert conv_flops(out, (64, 64)) == conv_flops(src, (64, 64))
    photo = read_photo(sorted((rendered["car"]).rglob("*.rgb.png"))[0])
    f = Model(str(src)).predict([photo])[0]
    i8 = Model(str(out)).predict([photo])[0]
    assert f.depth.shape == i8.depth.shape
    lo, hi = card["outputs"]["depth"]["range"]
    assert np.abs(f.depth - i8.depth).mean() < 0.02 * (hi - lo)
    assert np.abs(f.nocs - i8.nocs).mean() < 0.05          # a random tiny net: loose
    assert np.abs(f.mask - i8.mask).mean() < 0.05
    # An INT8 model is not quantized again.
    code, _, err = run(["export", out, "-o", tmp_path / "qq.onnx", "--int8", "--calib-data",
                        rendered["car"]], capsys)
    assert code == 2
    one_line(err, "already quantized")


def test_int8_option_errors(tiny_models, rendered, tmp_path, capsys):
    src = tiny_models["full"]
    cases = [
        (["--int8"], "--int8: needs --calib-data"),
        (["--calib-data", rendered["car"]], "--calib-data: only used with --int8"),
        ([], "exported again with --int8, or with --flip"),
        (["--int8", "--calib-data", tmp_path], "--calib-data"),
        (["--int8", "--calib-data", rendered["car"], "--frame-data", rendered["car"]],
         "--frame-data"),
    ]
    for extra, words in cases:
        code, _, err = run(["export", src, "-o", tmp_path / "q.onnx", *extra], capsys)
        assert code == 2, (extra, err)
        one_line(err, words)
        assert not (tmp_path / "q.onnx").exists()
    code, _, err = run(["export", src, "-o", src, "--int8", "--calib-data", rendered["car"]],
                       capsys)
    assert code == 2
    one_line(err, "also an input")


def test_card_runtime_settings(tiny_models, tmp_path, monkeypatch):
    import shutil

    from draco_cli import runtime
    from draco_cli.files import sha256
    from draco_cli.runtime import Model, ModelError

    card = json.loads(tiny_models["full"].with_suffix(".json").read_text())
    assert card["runtime"] == {"graph_optimization_level": "all", "intra_op_threads": 0,
                               "allow_spinning": "auto"}
    path = tmp_path / "m.onnx"
    shutil.copy(tiny_models["full"], path)
    for rt, ok in (({"graph_optimization_level": "basic", "intra_op_threads": 1,
                     "allow_spinning": False}, True),
                   ({"graph_optimization_level": "fast"}, False),
                   ({"intra_op_threads": -1}, False), ({"allow_spinning": "yes"}, False)):
        path.with_suffix(".json").write_text(json.dumps(dict(card, sha256=sha256(path),
                                                             runtime=rt)))
        if ok:
            m = Model(str(path))
            assert m.session.get_session_options().intra_op_num_threads == 1
        else:
            with pytest.raises(ModelError, match="runtime."):
                Model(str(path))
    cores = runtime.cpu_cores()
    monkeypatch.setattr(runtime.os, "getloadavg", lambda: (cores + 1.0, 0.0, 0.0))
    assert not runtime.spinning_pays(1)                  # a busy machine: no spinning
    monkeypatch.setattr(runtime.os, "getloadavg", lambda: (0.0, 0.0, 0.0))
    assert runtime.spinning_pays(cores)
