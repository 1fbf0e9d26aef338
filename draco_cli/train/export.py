"""Torch -> ONNX export of the DRACO network, with its model card and a parity check.

The graph takes an RGB image batch (B, 3, H, W) in [0, 1] (normalisation
is inside) and returns depth (B, 1, H, W), mask (B, 1, H, W) probabilities
and nocs (B, 3, H, W); batch and image size are dynamic (multiples of 32
keep the encoder's strides exact).
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import torch

from ..runtime import sha256
from .nets import DracoNet, NetConfig

OPSET = 17
OUTPUTS = ("depth", "mask", "nocs")


class _Graph(torch.nn.Module):
    def __init__(self, net: DracoNet):
        super().__init__()
        self.net = net

    def forward(self, image):
        out = self.net(image)
        nocs = out["nocs"] if "nocs" in out else torch.zeros_like(image)
        return out["depth"], out["mask"], nocs


def load_checkpoint(path: str | os.PathLike) -> tuple[DracoNet, dict]:
    state = torch.load(path, map_location="cpu", weights_only=False)
    net = DracoNet(NetConfig(**{k: tuple(v) if isinstance(v, list) else v
                                for k, v in state["net"].items()}))
    net.load_state_dict(state["model"])
    return net.eval(), state


def export_onnx(net: DracoNet, path: str | os.PathLike, size: tuple[int, int] = (128, 128)
                ) -> None:
    """Write the network as one ONNX graph (written to a temporary file, then renamed)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    dummy = torch.rand(1, 3, size[1], size[0])
    with torch.no_grad():
        torch.onnx.export(_Graph(net.eval()), (dummy,), str(tmp), opset_version=OPSET,
                          input_names=["image"], output_names=list(OUTPUTS), dynamo=False,
                          dynamic_axes={"image": {0: "batch", 2: "height", 3: "width"},
                                        **{o: {0: "batch", 2: "height", 3: "width"}
                                           for o in OUTPUTS}})
    os.replace(tmp, path)


def parity(net: DracoNet, path: str | os.PathLike, images: np.ndarray) -> dict[str, float]:
    """Max |ONNX Runtime - torch| per output on images (B, 3, H, W) float32 in [0, 1]."""
    import onnxruntime as ort

    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    got = dict(zip(OUTPUTS, sess.run(list(OUTPUTS), {"image": images.astype(np.float32)})))
    with torch.no_grad():
        ref = dict(zip(OUTPUTS, _Graph(net.eval())(torch.from_numpy(images))))
    return {k: float(np.abs(got[k] - ref[k].numpy()).max()) for k in OUTPUTS}


def write_card(onnx_path: str | os.PathLike, net: DracoNet, train_state: dict,
               metrics: dict | None = None, **extra) -> Path:
    """The model card JSON beside the .onnx: what a runtime and a user need to know."""
    onnx_path = Path(onnx_path)
    tcfg = train_state.get("train", {})
    card = {
        "format": "draco-model/1",
        "file": onnx_path.name, "sha256": sha256(onnx_path), "opset": OPSET,
        "category": extra.pop("category", None),
        "input": {"name": "image", "layout": "NCHW", "color": "RGB", "range": [0, 1],
                  "size": extra.pop("input_size", None),
                  "normalisation": {"mean": list(net.cfg.mean), "std": list(net.cfg.std),
                                    "inside_graph": True}},
        "outputs": {"depth": {"trained": True, "range": list(net.cfg.depth_range),
                              "units": "scene units at the training intrinsics"},
                    "mask": {"trained": True, "range": [0, 1]},
                    "nocs": {"trained": tcfg.get("stage") == "nocs",
                             "note": "" if tcfg.get("stage") == "nocs" else
                             "stage 1 model: the NOCS branch is untrained (issue 6)"}},
        "training_intrinsics": extra.pop("intrinsics", None),
        "network": net.cfg.to_dict(), "training": tcfg, "steps": train_state.get("step"),
        "metrics": metrics or {}, **extra,
    }
    path = onnx_path.with_suffix(".json")
    path.write_text(json.dumps(card, indent=1) + "\n")
    return path
