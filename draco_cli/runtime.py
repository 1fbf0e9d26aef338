"""Running an exported DRACO model: registry, ONNX Runtime session, pre/post-processing.

No torch here. A model is an .onnx file with its card (.json) beside it;
shipped models live in the package (draco_cli.models, the repository's
models/ folder) and are found by category name. The card's sha256 is
checked before a session is built.

Geometry is kept exact: images are letterboxed (uniform scale, centred
padding) into the model's input, the transform is recorded, and outputs are
mapped back to the input's pixels. Predicted depth is metric for the
training intrinsics; for another camera it is rescaled by the ratio of
focal lengths (in model-input pixels), since an object's apparent size is
f * size / depth.

Optionally (predict(refine=True) or a given box) a second pass runs on a
square crop around the object, zero-padded past the photo's edges like the
letterbox, and is pasted back; the crop's box maths is in draco_cli.refine.
"""
from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import cv2
import numpy as np

from . import io


class ModelError(ValueError):
    """A model that cannot be found, or whose card is missing or does not match."""


def shipped_models() -> dict[str, Path]:
    """{name: path} of the .onnx models installed with the package."""
    try:
        folder = resources.files("draco_cli.models")
    except ModuleNotFoundError:
        return {}
    return {Path(str(p)).stem: Path(str(p)) for p in folder.iterdir()
            if str(p).endswith(".onnx")}


def sha256(path: str | os.PathLike) -> str:
    """Hex sha256 of a file (model cards record it)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def resolve(model: str) -> tuple[Path, dict]:
    """Path and card of a model given by name (shipped) or by .onnx path; checks the card."""
    shipped = shipped_models()
    path = Path(model)
    if not path.is_file():
        if model not in shipped:
            names = ", ".join(sorted(shipped)) or "none installed"
            raise ModelError(f"{model}: no such model file or shipped model ({names})")
        path = shipped[model]
    card_path = path.with_suffix(".json")
    if not card_path.is_file():
        raise ModelError(f"{path}: model card {card_path.name} missing beside it")
    try:
        card = json.loads(card_path.read_text())
    except json.JSONDecodeError as e:
        raise ModelError(f"{card_path}: not valid JSON ({e})") from None
    if card.get("sha256") != sha256(path):
        raise ModelError(f"{path}: sha256 differs from its card {card_path.name} "
                         "(file changed or wrong card)")
    return path, card


@dataclass
class Letterbox:
    """Resize by (sx, sy) and pad to the model's input at integer offsets (ox, oy).

    With pixel centres at integers, an input pixel p lands at model pixel
    m = sx * (p + 0.5) - 0.5 + ox (and likewise in y); cv2.resize follows the
    same convention, so forward and backward are exact inverses.
    """

    sx: float
    sy: float
    ox: int
    oy: int
    inner: tuple[int, int]       # (w, h) of the resized image inside the model input
    input_size: tuple[int, int]  # (W, H) of the image given
    model_size: tuple[int, int]  # (W, H) of the network input

    @classmethod
    def fit(cls, width: int, height: int, model_w: int, model_h: int) -> "Letterbox":
        s = min(model_w / width, model_h / height)
        nw, nh = max(1, min(model_w, round(width * s))), max(1, min(model_h, round(height * s)))
        return cls(nw / width, nh / height, (model_w - nw) // 2, (model_h - nh) // 2,
                   (nw, nh), (width, height), (model_w, model_h))

    @property
    def scale(self) -> float:
        return self.sx

    def forward(self, img: np.ndarray) -> np.ndarray:
        """Input image (H, W, C) -> (h, w, C) model input, zero padding."""
        nw, nh = self.inner
        interp = cv2.INTER_AREA if nw < self.input_size[0] else cv2.INTER_LINEAR
        small = cv2.resize(img, (nw, nh), interpolation=interp)
        canvas = np.zeros((self.model_size[1], self.model_size[0]) + img.shape[2:], img.dtype)
        canvas[self.oy:self.oy + nh, self.ox:self.ox + nw] = small.reshape(
            (nh, nw) + img.shape[2:])
        return canvas

    def backward(self, out: np.ndarray, interpolation=cv2.INTER_LINEAR) -> np.ndarray:
        """Model-size map (h, w[, C]) -> the input image's pixels."""
        nw, nh = self.inner
        crop = np.ascontiguousarray(out[self.oy:self.oy + nh, self.ox:self.ox + nw])
        return cv2.resize(crop, self.input_size, interpolation=interpolation)


def read_photo(path: str | os.PathLike) -> np.ndarray:
    """A photo as (H, W, 3) float32 RGB in [0, 1]: 8- or 16-bit, gray, RGBA, EXIF-rotated."""
    path = Path(path)
    data = io.read_file_bytes(path)
    # The header's size is checked first (io.MAX_PIXELS): imdecode would allocate it.
    img = io.decode_image(path, data, cv2.IMREAD_COLOR | cv2.IMREAD_ANYDEPTH)  # applies EXIF
    top = 65535.0 if img.dtype == np.uint16 else 255.0
    return np.ascontiguousarray(img[..., ::-1], dtype=np.float32) / np.float32(top)


class Model:
    """An exported DRACO model on ONNX Runtime (CPU)."""

    def __init__(self, model: str = "car", threads: int = 0):
        import onnxruntime as ort

        self.path, self.card = resolve(model)
        opts = ort.SessionOptions()
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        opts.intra_op_num_threads = threads or (os.cpu_count() or 1)
        self.session = ort.InferenceSession(str(self.path), opts,
                                            providers=["CPUExecutionProvider"])
        size = self.card.get("input", {}).get("size") or [128, 128]
        self.size = (int(size[0]), int(size[1]))
        K = self.card.get("training_intrinsics")
        self.train_focal = float(np.asarray(K)[0, 0]) if K is not None else None
        self.nocs_trained = bool(self.card.get("outputs", {}).get("nocs", {}).get("trained"))
        # RANSAC inlier distance matched to this model's depth error (chosen on val; card).
        self.ransac_threshold = self.card.get("pose", {}).get("ransac_threshold")

    def _framing(self, key: str, table: dict, default: float) -> float:
        given = self.card.get("refine", {}).get(key)
        return float(given) if given is not None else table.get(self.card.get("category"),
                                                                default)

    @property
    def margin(self) -> float:
        """Crop margin of the second pass (draco_cli.refine.MARGIN): the card's
        refine.margin, else the one measured for the model's category."""
        from . import refine

        return self._framing("margin", refine.MARGIN, refine.DEFAULT_MARGIN)

    @property
    def dy(self) -> float:
        """Where the object's box sits below the crop's centre, fraction of the crop
        (draco_cli.refine.DY): the card's refine.dy, else the category's."""
        from . import refine

        return self._framing("dy", refine.DY, refine.DEFAULT_DY)

    def predict(self, images: list[np.ndarray], focals: list[float | None] | None = None,
                batch: int = 8, refine: bool = False, boxes: list | None = None,
                margin: float | None = None, dy: float | None = None
                ) -> list[dict[str, np.ndarray]]:
        """Maps for RGB images (H, W, 3) float in [0, 1], at each image's own size.

        focals: the focal length (pixels of that image) per image, to rescale
        depth from the training camera; None keeps the model's depth.
        Returns per image: depth (H, W), mask (H, W) probabilities, nocs (H, W, 3).

        refine: find the object first (the CLI's --refine): a first pass on the
        whole photo, then a second on the square crop around the largest
        connected component of its mask > 0.5 (draco_cli.refine), pasted back;
        outside the crop, mask, NOCS and depth are 0 (the object is
        what the crop holds; blobs the first pass put elsewhere are dropped). A
        photo whose first-pass mask is empty keeps its first pass. boxes: per
        image an object box (x, y, w, h) inside the photo, or None; a given box
        replaces the first pass for that image (the crop is made from it in the
        same way), with or without refine. margin, dy: the crop's framing
        (default self.margin, self.dy; draco_cli.refine.square_crop). Refined
        images also get "crop": (x0, y0, s, s), the square that was cut out (it
        may extend past the photo, where it is zero-padded).
        """
        from . import refine as R

        n = len(images)
        focals = list(focals) if focals else [None] * n
        boxes = list(boxes) if boxes else [None] * n
        if len(focals) != n or len(boxes) != n:
            raise ValueError(f"{n} images, {len(focals)} focals, {len(boxes)} boxes")
        for im, box in zip(images, boxes):
            if box is not None:
                R.check_inside(box, im.shape[1], im.shape[0])
        first = [k for k in range(n) if boxes[k] is None]
        results: list[dict | None] = [None] * n
        for k, maps in zip(first, self._run([images[k] for k in first],
                                            [focals[k] for k in first], batch)):
            results[k] = maps
        if not refine and len(first) == n:
            return results
        margin = self.margin if margin is None else margin
        crops = {}
        for k in range(n):
            box = boxes[k] if boxes[k] is not None else \
                R.mask_box(results[k]["mask"] > 0.5) if refine else None
            if box is not None:
                H, W = images[k].shape[:2]
                crops[k] = R.square_crop(box, margin, round(R.MIN_SIDE_FRACTION * max(W, H)),
                                         self.dy if dy is None else dy)
        order = sorted(crops)
        # The focal in photo pixels is the crop's too (a crop moves the principal point
        # only); the crop's letterbox scale then gives its depth the right scale.
        second = self._run([R.cut_out(images[k], crops[k]) for k in order],
                           [focals[k] for k in order], batch)
        for k, maps in zip(order, second):
            H, W = images[k].shape[:2]
            results[k] = {key: R.paste(v, crops[k], W, H) for key, v in maps.items()}
            results[k]["crop"] = crops[k]
        return results

    def _run(self, images: list[np.ndarray], focals: list[float | None],
             batch: int) -> list[dict[str, np.ndarray]]:
        """One pass of the network: the maps of images (H, W, 3) letterboxed whole."""
        boxes = [Letterbox.fit(im.shape[1], im.shape[0], *self.size) for im in images]
        results = []
        for b in range(0, len(images), batch):
            x = np.stack([box.forward(im) for box, im in zip(boxes[b:b + batch],
                                                              images[b:b + batch])])
            depth, mask, nocs = self.session.run(
                ["depth", "mask", "nocs"], {"image": x.transpose(0, 3, 1, 2).astype(np.float32)})
            for k, box in enumerate(boxes[b:b + batch]):
                d = box.backward(depth[k, 0])
                f = focals[b + k]
                if f is not None and self.train_focal:
                    d = d * (f * box.scale / self.train_focal)
                results.append({"depth": d, "mask": box.backward(mask[k, 0]),
                                "nocs": box.backward(nocs[k].transpose(1, 2, 0),
                                                     cv2.INTER_NEAREST)})
        return results
