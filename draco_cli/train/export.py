"""Torch -> ONNX export of the DRACO network, with its model card and a parity check.

The graph takes an RGB image batch (B, 3, H, W) in [0, 1] (normalisation
is inside) and returns depth (B, 1, H, W), mask (B, 1, H, W) probabilities
and nocs (B, 3, H, W); batch and image size are dynamic (multiples of 32
keep the encoder's strides exact).
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch

from ..dataset import DatasetError
from .. import files
from .nets import DracoNet, NetConfig
from . import NOCS_STAGES
from .ortgraph import RUNTIME

OPSET = 17
OUTPUTS = ("depth", "mask", "nocs")


class _Graph(torch.nn.Module):
    """The exported graph; frame (A (3, 3), b (3,)) maps the learned NOCS frame to the
    documented one (nocs' = clamp(A nocs + b, 0, 1)), folded in as one 1x1 linear map;
    mask_offset is added to the mask logits (see mask_prior_offset)."""

    def __init__(self, net: DracoNet, frame: tuple[np.ndarray, np.ndarray] | None = None,
                 mask_offset: float = 0.0):
        super().__init__()
        self.net = net
        self.mask_offset = float(mask_offset)
        A, b = frame if frame is not None else (np.eye(3), np.zeros(3))
        self.register_buffer("A", torch.as_tensor(np.asarray(A), dtype=torch.float32))
        self.register_buffer("b", torch.as_tensor(np.asarray(b), dtype=torch.float32))
        self.folded = frame is not None

    def forward(self, image):
        out = self.net(image)
        nocs = out["nocs"] if "nocs" in out else torch.zeros_like(image)
        if self.folded:
            nocs = (torch.einsum("ij,bjhw->bihw", self.A, nocs)
                    + self.b.view(1, 3, 1, 1)).clamp(0, 1)
        mask = torch.sigmoid(out["mask_logits"] + self.mask_offset) if self.mask_offset \
            else out["mask"]
        return out["depth"], mask, nocs


def mask_prior_offset(info, split: str = "train", every: int = 4) -> float:
    """log of the split's mean foreground fraction f.

    L_m weights foreground pixels by 1 / f, which multiplies the odds the mask head learns
    by 1 / f; adding log f to its logits gives calibrated probabilities again, so that 0.5
    is the threshold. Reads training masks only (weak supervision, no GT depth or NOCS)."""
    from ..dataset import load_instance

    fractions = [load_instance(info, n, ground_truth=False).mask.mean()
                 for n in info.split(split)[::every]]
    if not fractions:
        raise DatasetError(f"{info.root}: split {split!r} is empty")
    return float(np.log(max(np.mean(fractions), 1e-3)))


@torch.no_grad()
def estimate_frame(net: DracoNet, info, split: str = "val", every: int = 5, seed: int = 0
                   ) -> dict:
    """The one similarity (reflection allowed) from the net's learned NOCS frame to the
    documented frame (the GT NOCS of the split's views: it picks the frame for the whole
    category, it supervises nothing). Returns {"A", "b", "s", "reflection", ...}."""
    from ..dataset import load_instance
    from ..geometry.similarity import FrameFit

    frame = FrameFit(np.random.default_rng(seed))
    for name in info.split(split):
        d = load_instance(info, name)
        views = np.arange(0, len(d.rgb), every)
        x = torch.from_numpy(d.rgb[views]).permute(0, 3, 1, 2).float() / 255
        pred = net.eval()(x)["nocs"].permute(0, 2, 3, 1).numpy()
        for k, v in enumerate(views):
            frame.add(pred[k], d.mask[v], d.nocs[v], d.mask[v])
    a, b = frame.pairs()
    F = frame.fit()
    s, R, t = F.s, F.R, F.t
    err = np.linalg.norm(F(a) - b, axis=1)
    reflection = bool(np.linalg.det(R) < 0)
    return {"A": (s * R).tolist(), "b": t.tolist(), "s": float(s), "reflection": reflection,
            "rotation": (R @ np.diag([1, 1, -1.0]) if reflection else R).tolist(),
            "mirror_axis": "z" if reflection else None, "fitted_on": f"{info.root}:{split}",
            "views": len(frame), "mean_error_after": float(err.mean())}


def load_checkpoint(path: str | os.PathLike) -> tuple[DracoNet, dict]:
    state = torch.load(path, map_location="cpu", weights_only=False)
    net = DracoNet(NetConfig(**{k: tuple(v) if isinstance(v, list) else v
                                for k, v in state["net"].items()}))
    net.load_state_dict(state["model"])
    return net.eval(), state


def export_onnx(net: DracoNet, path: str | os.PathLike, size: tuple[int, int] = (128, 128),
                frame: tuple[np.ndarray, np.ndarray] | None = None,
                mask_offset: float = 0.0, optimize: bool = True) -> None:
    """Write the network as one ONNX graph (written to a temporary file, then renamed);
    frame and mask_offset are folded into it (see _Graph). optimize: rewrite it for ONNX
    Runtime's CPU provider (train.ortgraph.optimize: the same outputs within a few 1e-6;
    at a size of multiples of 32 the graph then needs H and W multiples of 32)."""
    dummy = torch.rand(1, 3, size[1], size[0])
    with files.atomic_path(path) as tmp, torch.no_grad():
        torch.onnx.export(_Graph(net.eval(), frame, mask_offset), (dummy,), str(tmp), opset_version=OPSET,
                          input_names=["image"], output_names=list(OUTPUTS), dynamo=False,
                          dynamic_axes={"image": {0: "batch", 2: "height", 3: "width"},
                                        **{o: {0: "batch", 2: "height", 3: "width"}
                                           for o in OUTPUTS}})
        if optimize:
            import onnx

            from . import ortgraph

            onnx.save(ortgraph.optimize(onnx.load(str(tmp)), size), str(tmp))


def parity(net: DracoNet, path: str | os.PathLike, images: np.ndarray,
           frame: tuple[np.ndarray, np.ndarray] | None = None,
           mask_offset: float = 0.0) -> dict[str, float]:
    """Max |ONNX Runtime - torch| per output on images (B, 3, H, W) float32 in [0, 1]."""
    import onnxruntime as ort

    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    got = dict(zip(OUTPUTS, sess.run(list(OUTPUTS), {"image": images.astype(np.float32)})))
    with torch.no_grad():
        ref = dict(zip(OUTPUTS, _Graph(net.eval(), frame, mask_offset)(
            torch.from_numpy(images))))
    return {k: float(np.abs(got[k] - ref[k].numpy()).max()) for k in OUTPUTS}


NOCS_NOTES = {"nocs": "",
              "supervised": "baseline, not DRACO: the NOCS branch learned by L1 from "
                            "ground-truth NOCS (draco train --stage supervised)"}


def write_card(onnx_path: str | os.PathLike, net: DracoNet, train_state: dict,
               metrics: dict | None = None, **extra) -> Path:
    """The model card JSON beside the .onnx: what a runtime and a user need to know."""
    onnx_path = Path(onnx_path)
    tcfg = train_state.get("train", {})
    offset = extra.pop("mask_offset", 0.0)
    card = {
        "format": "draco-model/1",
        "file": onnx_path.name, "sha256": files.sha256(onnx_path), "opset": OPSET,
        "category": extra.pop("category", None),
        "input": {"name": "image", "layout": "NCHW", "color": "RGB", "range": [0, 1],
                  "size": extra.pop("input_size", None),
                  "normalisation": {"mean": list(net.cfg.mean), "std": list(net.cfg.std),
                                    "inside_graph": True}},
        "outputs": {"depth": {"trained": True, "range": list(net.cfg.depth_range),
                              "units": "scene units at the training intrinsics"},
                    "mask": {"trained": True, "range": [0, 1], "logit_offset": offset,
                             "note": "calibrated: log(training foreground fraction) added to "
                                     "the logits, undoing L_m's class weight; threshold 0.5"
                             if offset else "as trained (class-weighted BCE)"},
                    "nocs": {"trained": tcfg.get("stage") in NOCS_STAGES,
                             "note": NOCS_NOTES.get(tcfg.get("stage"),
                                                    "stage 1 model: the NOCS branch is untrained"),
                             "frame": extra.pop("frame", None) or "as learned (not folded)"}},
        "training_intrinsics": extra.pop("intrinsics", None),
        "network": net.cfg.to_dict(), "training": tcfg, "steps": train_state.get("step"),
        "metrics": metrics or {},
        "runtime": dict(RUNTIME), **extra,
    }
    path = onnx_path.with_suffix(".json")
    files.write_json(path, card, sort_keys=False)
    return path
