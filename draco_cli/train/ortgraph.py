"""The exported graph made to run well on ONNX Runtime's CPU provider, its cost in FLOPs,
and its INT8 (static, calibrated) version. Needs the ``onnx`` package, not torch.

Passes (optimize), each measured on the car model on the 2-core development machine
(docs/RESULTS.md, "Inference on ONNX Runtime's CPU provider"); every one keeps the
outputs equal to the unoptimized graph within a few 1e-6:

- elu: ONNX Runtime's Elu is a scalar loop (2.6 ns an element against 0.5 for Exp);
  elu(x) = max(x, exp(min(x, 0)) - 1), four vectorised elementwise ops, is the same
  function (e^x - 1 >= x for x <= 0, and 0 < x for x > 0).
- resize: torch exports interpolate(size=skip.shape) as a Resize whose sizes are
  computed from Shape/Gather/Concat at run time; ONNX Runtime's NCHWc layout pass only
  takes a Resize with constant scales, so every other Resize leaves the blocked layout
  and comes back (two reorders). At input sizes that are multiples of 32 (the encoder's
  stride) each decoder step is an exact x2, so the sizes become constant scales
  (1, 1, 2, 2); the graph then needs H and W multiples of 32 (the card's input size is
  one, and draco's runtime always feeds it).
- heads: the depth and mask heads read the same tensor with 1-output-channel 3x3
  convolutions, which the NCHWc layout pads to 8 output channels each; one convolution
  of their stacked filters and a Split cost one padded convolution instead of two. The
  same rule (sibling convolutions of one input whose outputs feed no convolution) also
  merges the two decoders' 1x1 reduce and skip projections of each encoder feature.
"""
from __future__ import annotations

import logging
import os

import numpy as np

from .. import files

STRIDE = 32         # the encoder's total stride: input sizes that keep every x2 exact
# The model card's runtime section: how draco's runtime builds the session (runtime.Model).
# ORT_ENABLE_ALL: the NCHWc layout, 2.6x the speed of no graph optimization on the car
# model; every core; worker threads spin only on a machine with free cores.
RUNTIME = {"graph_optimization_level": "all", "intra_op_threads": 0, "allow_spinning": "auto"}


def _onnx():
    import onnx

    return onnx


def optimize(model, size: tuple[int, int] | None = None, passes=("elu", "resize", "heads")):
    """The passes above on an onnx ModelProto (changed in place and returned). size:
    (W, H) the graph will run at; the resize pass needs both multiples of STRIDE and is
    skipped otherwise (or when size is None)."""
    if "elu" in passes:
        _elu(model)
    if "resize" in passes and size is not None and all(s % STRIDE == 0 for s in size):
        _resize_scales(model)
    if "heads" in passes:
        _merge_heads(model)
    _prune(model)
    return model


def applied(size: tuple[int, int] | None, passes=("elu", "resize", "heads")) -> list[str]:
    """The passes optimize() applies at size (for the model card)."""
    return [p for p in passes if p != "resize" or (
        size is not None and all(s % STRIDE == 0 for s in size))]


def _const(model, name: str, value: np.ndarray) -> str:
    from onnx import numpy_helper

    if not any(i.name == name for i in model.graph.initializer):
        model.graph.initializer.append(numpy_helper.from_array(value, name))
    return name


def _replace_nodes(model, nodes) -> None:
    del model.graph.node[:]
    model.graph.node.extend(nodes)


def _elu(model) -> None:
    from onnx import helper

    nodes, k = [], 0
    for n in model.graph.node:
        alpha = next((a.f for a in n.attribute if a.name == "alpha"), 1.0)
        if n.op_type != "Elu" or n.domain not in ("", "ai.onnx") or alpha != 1.0:
            nodes.append(n)
            continue
        zero = _const(model, "elu/zero", np.zeros((), np.float32))
        one = _const(model, "elu/one", np.ones((), np.float32))
        x, y, p = n.input[0], n.output[0], f"{n.name or 'Elu'}/elu{k}/"
        k += 1
        nodes += [helper.make_node("Min", [x, zero], [p + "neg"], name=p + "Min"),
                  helper.make_node("Exp", [p + "neg"], [p + "exp"], name=p + "Exp"),
                  helper.make_node("Sub", [p + "exp", one], [p + "expm1"], name=p + "Sub"),
                  helper.make_node("Max", [x, p + "expm1"], [y], name=p + "Max")]
    _replace_nodes(model, nodes)


def _resize_scales(model) -> None:
    scales = None
    for n in model.graph.node:
        if n.op_type == "Resize" and len(n.input) == 4 and n.input[3]:
            scales = scales or _const(model, "resize/x2", np.array([1, 1, 2, 2], np.float32))
            n.input[2] = scales
            del n.input[3]


def _merge_heads(model) -> None:
    """Sibling convolutions (same input, kernel and attributes, constant weights and bias)
    whose outputs feed no convolution: one convolution of the stacked filters + Split."""
    from onnx import helper, numpy_helper

    inits = {i.name: i for i in model.graph.initializer}
    feeds_conv = {i for n in model.graph.node if n.op_type == "Conv" for i in n.input}
    groups: dict = {}
    for n in model.graph.node:
        if (n.op_type == "Conv" and len(n.input) == 3 and n.input[1] in inits
                and n.input[2] in inits and n.output[0] not in feeds_conv):
            key = (n.input[0], tuple(inits[n.input[1]].dims[1:]),
                   tuple(sorted(a.SerializeToString() for a in n.attribute)))
            groups.setdefault(key, []).append(n)
    for key, convs in groups.items():
        if len(convs) < 2:
            continue
        name = convs[0].name + "/merged"
        w = np.concatenate([numpy_helper.to_array(inits[c.input[1]]) for c in convs])
        b = np.concatenate([numpy_helper.to_array(inits[c.input[2]]) for c in convs])
        split = np.array([inits[c.input[1]].dims[0] for c in convs], np.int64)
        conv = helper.make_node("Conv", [key[0], _const(model, name + "/W", w),
                                         _const(model, name + "/B", b)], [name], name=name)
        conv.attribute.extend(convs[0].attribute)
        cut = helper.make_node("Split", [name, _const(model, name + "/sizes", split)],
                               [c.output[0] for c in convs], axis=1, name=name + "/Split")
        merged = {c.output[0] for c in convs}
        nodes, placed = [], False
        for n in model.graph.node:
            if n.op_type == "Conv" and n.output[0] in merged:
                if not placed:
                    nodes += [conv, cut]
                    placed = True
                continue
            nodes.append(n)
        _replace_nodes(model, nodes)


def _prune(model) -> None:
    """Drop nodes and initializers that no graph output depends on."""
    g = model.graph
    need = {o.name for o in g.output}
    keep = []
    for n in reversed(list(g.node)):
        if any(o in need for o in n.output):
            keep.append(n)
            need.update(i for i in n.input if i)
    _replace_nodes(model, reversed(keep))
    inits = [i for i in g.initializer if i.name in need]
    del g.initializer[:]
    g.initializer.extend(inits)


def conv_flops(path: str | os.PathLike, size: tuple[int, int], batch: int = 1) -> tuple[int, int]:
    """(FLOPs, convolutions) of one forward pass at size (W, H): 2 x the multiply-adds of
    every convolution (float Conv, or a QDQ graph's Conv on dequantized weights), from
    the output shapes ONNX Runtime computes; elementwise ops, norms and resizes are not
    counted."""
    import onnxruntime as ort

    onnx = _onnx()
    model = onnx.load(str(path))
    g = model.graph
    inits = {i.name: i for i in g.initializer}
    made = {o: n for n in g.node for o in n.output}
    convs = [n for n in g.node if n.op_type in ("Conv", "QLinearConv", "ConvInteger")]
    outputs = {o.name for o in g.output}
    for n in convs:
        if n.output[0] not in outputs:
            g.output.append(onnx.helper.make_empty_tensor_value_info(n.output[0]))
    opts = ort.SessionOptions()
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
    opts.log_severity_level = 4
    sess = ort.InferenceSession(model.SerializeToString(), opts,
                                providers=["CPUExecutionProvider"])
    image = np.zeros((batch, 3, size[1], size[0]), np.float32)
    outs = sess.run([n.output[0] for n in convs], {sess.get_inputs()[0].name: image})
    total = 0
    for n, out in zip(convs, outs):
        w = n.input[3] if n.op_type == "QLinearConv" else n.input[1]
        while w not in inits and w in made:          # DequantizeLinear, Transpose...
            w = made[w].input[0]
        _, cin_per_group, kh, kw = inits[w].dims
        total += 2 * out.size * cin_per_group * kh * kw
    return total, len(convs)


def calibration_images(root: str | os.PathLike, size: tuple[int, int], split: str = "val",
                       every: int = 10, start: int = 0) -> np.ndarray:
    """(N, 3, H, W) float32 network inputs from every `every`-th view (from view start) of
    the split's instances, letterboxed to size (W, H) as draco's runtime does."""
    from ..dataset import DatasetError, load_dataset, load_instance
    from ..letterbox import Letterbox

    info = load_dataset(root)
    names = info.split(split)
    if not names:
        raise DatasetError(f"{info.root}: split {split!r} is empty: no calibration images")
    images = []
    for name in names:
        rgb = load_instance(info, name, ground_truth=False).rgb
        for v in range(start, len(rgb), every):
            img = rgb[v].astype(np.float32) / 255
            box = Letterbox.fit(img.shape[1], img.shape[0], *size)
            images.append(box.forward(img).transpose(2, 0, 1))
    if not images:
        raise DatasetError(f"{info.root}: split {split!r} has no view {start} to calibrate on")
    return np.ascontiguousarray(np.stack(images))


def compare(float_path, int8_path, images: np.ndarray, batch: int = 8) -> dict:
    """How far the INT8 graph's outputs are from the float graph's on images: mean and
    max |difference| of depth and NOCS (NOCS over the float mask's foreground), and the
    IoU of the two masks thresholded at 0.5 (pooled over the images)."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.log_severity_level = 4
    outs = []
    for path in (float_path, int8_path):
        sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        parts = [sess.run(["depth", "mask", "nocs"], {"image": images[b:b + batch]})
                 for b in range(0, len(images), batch)]
        outs.append([np.concatenate(p) for p in zip(*parts)])
    (d0, m0, n0), (d1, m1, n1) = outs
    f0, f1 = m0 > 0.5, m1 > 0.5
    fg = np.broadcast_to(f0, n0.shape)
    nocs = np.abs(n1 - n0)[fg] if fg.any() else np.zeros(1)
    return {"images": int(len(images)),
            "mask_iou": float((f0 & f1).sum() / max((f0 | f1).sum(), 1)),
            "depth_mean_abs": float(np.abs(d1 - d0).mean()),
            "depth_max_abs": float(np.abs(d1 - d0).max()),
            "nocs_mean_abs": float(nocs.mean()), "nocs_max_abs": float(nocs.max())}


def _heads(model) -> list[str]:
    """The convolutions from which a graph output is reached through no other one."""
    users: dict[str, list] = {}
    for n in model.graph.node:
        for i in n.input:
            users.setdefault(i, []).append(n)
    outputs = {o.name for o in model.graph.output}
    heads = []
    for conv in (n for n in model.graph.node if n.op_type == "Conv"):
        todo, seen, reaches = list(conv.output), set(), False
        while todo and not reaches:
            t = todo.pop()
            reaches = t in outputs
            for n in users.get(t, []):
                if n.op_type != "Conv" and n.name not in seen:
                    seen.add(n.name)
                    todo.extend(n.output)
        if reaches:
            heads.append(conv.name)
    return heads


def quantize_int8(float_path: str | os.PathLike, out: str | os.PathLike, images: np.ndarray,
                  batch: int = 8, exclude_heads: bool = True) -> dict:
    """Static INT8 quantization of the convolutions (QDQ format, per-channel int8 weights
    on a 7-bit range, uint8 activations, min-max ranges calibrated on images (N, 3, H, W)).
    Instance norm, ELU, resize and the output heads stay float (exclude_heads: the first and
    the output convolutions too: they carry the input's colours and the outputs' precision).
    Writes out (through a temporary file); returns the settings, for the model card.

    Why 7 bits: on x86 CPUs without VNNI (as session 31's AVX2 development machine)
    ONNX Runtime multiplies uint8 by int8 with an instruction that adds pairs of products
    into a saturating 16-bit sum. With full-range weights the car's INT8 graph there was
    0.93 mask IoU from its float graph (0.985 on the machine it was made on). With weights
    in [-64, 64] a pair is at most 2 * 255 * 64 < 2**15, so nothing saturates (0.982)."""
    from onnxruntime.quantization import (CalibrationDataReader, CalibrationMethod, QuantFormat,
                                          QuantType, quantize_static)

    class Reader(CalibrationDataReader):
        def __init__(self):
            self.i = 0

        def get_next(self):
            if self.i >= len(images):
                return None
            x = images[self.i:self.i + batch]
            self.i += batch
            return {"image": x}

    onnx = _onnx()
    model = onnx.load(str(float_path))
    convs = [n.name for n in model.graph.node if n.op_type == "Conv"]
    excluded = [convs[0]] + _heads(model) if exclude_heads else []
    level = logging.getLogger().level
    logging.getLogger().setLevel(logging.ERROR)    # "consider pre-processing" warnings
    try:
        with files.atomic_path(out) as tmp:
            quantize_static(str(float_path), str(tmp), Reader(), quant_format=QuantFormat.QDQ,
                            per_channel=True, activation_type=QuantType.QUInt8,
                            weight_type=QuantType.QInt8, op_types_to_quantize=["Conv"],
                            nodes_to_exclude=excluded, calibrate_method=CalibrationMethod.MinMax,
                            reduce_range=True)
    finally:
        logging.getLogger().setLevel(level)
    return {"format": "QDQ", "weights": "int8 on a 7-bit range (reduce_range), per output channel",
            "activations": "uint8", "calibration": "min-max", "quantized": "Conv",
            "convolutions_quantized": len(convs) - len(excluded),
            "kept_float": excluded, "calibration_images": int(len(images))}
