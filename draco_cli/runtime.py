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
Optionally (isolate) the mask is predicted again on the photo with everything
outside the first mask set to grey, the plain studio backdrop the renders have:
structure behind the object (lettering, a floor's edge) no longer joins it;
a model trained for that input (its card's training.isolate) takes all its
maps from the grey pass.
"""
from __future__ import annotations

import json
import os
from importlib import resources
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from . import files, graphcache
from .errors import DracoError
from .conventions import GRABCUT_SIDE, ISOLATION_GREY, foreground
from .geometry.depth_scale import SCALE_RANGE
from .files import sha256
from .letterbox import Letterbox
from .maps import Maps


# The isolating pass (Model.set_isolate): how far (network pixels) from the second
# pass's foreground the first's is kept: against the grey edge the second pass's outline
# shrinks by a pixel or two, which is not the object's. 1 to 4 measured on val: 4 costs
# it least (docs/RESULTS.md, session 26). Its backdrop: conventions.ISOLATION_GREY.
ISOLATION_KEEP = 4


def isolation_backdrop(img: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """(H, W, 3) float32: what the isolating pass sees, img (H, W, 3) with every pixel
    outside keep (H, W) bool set to ISOLATION_GREY."""
    return np.where(keep[..., None], img, np.float32(ISOLATION_GREY)).astype(np.float32)


class ModelError(DracoError):
    """A model that cannot be found, or whose card is missing or does not match."""


def shipped_models() -> dict[str, Path]:
    """{name: path} of the .onnx models installed with the package."""
    try:
        folder = resources.files("draco_cli.models")
    except ModuleNotFoundError:
        return {}
    return {Path(str(p)).stem: Path(str(p)) for p in folder.iterdir()
            if str(p).endswith(".onnx")}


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
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ModelError(f"{card_path}: not valid JSON ({e})") from None
    except OSError as e:
        raise ModelError(f"{card_path}: cannot read ({e.strerror or e})") from None
    if not isinstance(card, dict):
        raise ModelError(f"{card_path}: a model card is a JSON object, this file holds a "
                         f"{type(card).__name__}")
    if card.get("sha256") != graphcache.file_sha256(path, sha256):
        raise ModelError(f"{path}: sha256 differs from its card {card_path.name} "
                         "(file changed or wrong card)")
    _check_card(card, card_path)
    return path, card


def _check_card(card: dict, card_path: Path) -> None:
    """The card's fields that the runtime reads, checked (one-line ModelError)."""
    size = (card.get("input") or {}).get("size", [128, 128]) if isinstance(
        card.get("input", {}), dict) else None
    if not (isinstance(size, list) and len(size) == 2
            and all(isinstance(v, int) and not isinstance(v, bool) and 16 <= v <= 8192
                    for v in size)):
        raise ModelError(f"{card_path}: input.size: expected [width, height], integers from "
                         f"16 to 8192, got {size!r}")
    K = card.get("training_intrinsics")
    if K is not None:
        try:
            arr = np.asarray(K, dtype=np.float64)
        except (TypeError, ValueError):
            arr = None
        if arr is None or arr.shape != (3, 3) or not np.isfinite(arr).all() or arr[0, 0] <= 0:
            raise ModelError(f"{card_path}: training_intrinsics: expected a 3x3 matrix with a "
                             "positive focal length")
    for key in ("outputs", "pose", "refine", "depth_calibration"):
        if not isinstance(card.get(key, {}), dict):
            raise ModelError(f"{card_path}: {key}: expected a JSON object")
    rt = card.get("runtime", {})
    if not isinstance(rt, dict):
        raise ModelError(f"{card_path}: runtime: expected a JSON object")
    if rt.get("graph_optimization_level", "all") not in _LEVELS:
        raise ModelError(f"{card_path}: runtime.graph_optimization_level: expected one of "
                         f"{', '.join(_LEVELS)}, got {rt['graph_optimization_level']!r}")
    n = rt.get("intra_op_threads", 0)
    if not (isinstance(n, int) and not isinstance(n, bool) and 0 <= n <= 4096):
        raise ModelError(f"{card_path}: runtime.intra_op_threads: expected an integer >= 0 "
                         f"(0 = every core), got {n!r}")
    if rt.get("allow_spinning", "auto") not in ("auto", True, False):
        raise ModelError(f"{card_path}: runtime.allow_spinning: expected \"auto\", true or "
                         f"false, got {rt['allow_spinning']!r}")
    t = card.get("pose", {}).get("ransac_threshold")
    if t is not None and not (isinstance(t, (int, float)) and 0 < t < 1):
        raise ModelError(f"{card_path}: pose.ransac_threshold: expected a number in (0, 1), "
                         f"got {t!r}")
    problem = grabcut_problem(card.get("test_time", {}).get("grabcut"))
    if problem:
        raise ModelError(f"{card_path}: {problem}")
    k = card_depth_scale(card)
    lo, hi = SCALE_RANGE
    if not (isinstance(k, (int, float)) and not isinstance(k, bool) and lo <= k <= hi):
        raise ModelError(f"{card_path}: depth_calibration.scale: expected a number from {lo} "
                         f"to {hi}, got {k!r}")


def grabcut_problem(section) -> str | None:
    """What is wrong with a card's test_time.grabcut, or None: absent, false, or the
    keyword arguments segment.grabcut_foreground takes from a card. _check_card and
    draco export --grabcut both read it, so a card and the option agree."""
    if section is None or section is False:
        return None
    try:
        _check_grabcut(section)
    except ValueError as e:
        return f"test_time.grabcut{e}"
    return None


def _check_grabcut(section) -> None:
    """Raises ValueError(".key: what is wrong") for grabcut_problem."""
    def band(part: dict, where: str) -> None:
        lo, hi = part.get("sure_bg"), part.get("sure_fg")
        if lo is None or hi is None:
            raise ValueError(f"{where}: needs sure_bg and sure_fg")
        for name, v in (("sure_bg", lo), ("sure_fg", hi)):
            if not (_number(v) and 0 <= v <= 1):
                raise ValueError(f"{where}.{name}: expected a probability, got {v!r}")
        if not lo < 0.5 < hi:
            raise ValueError(f"{where}: needs sure_bg < 0.5 < sure_fg, got {lo!r}, {hi!r}")
        n = part.get("iterations", 1)
        if not (isinstance(n, int) and not isinstance(n, bool) and n >= 1):
            raise ValueError(f"{where}.iterations: expected an integer >= 1, got {n!r}")

    if not isinstance(section, dict):
        raise ValueError(f": expected false or a JSON object, got {section!r}")
    known = {"sure_bg", "sure_fg", "iterations", "relative", "window", "max_side",
             "fill_holes", "large"}
    if set(section) - known:
        raise ValueError(f": unknown key {sorted(set(section) - known)[0]!r}")
    band(section, "")
    for key, large_too in (("relative", False), ("window", True), ("fill_holes", True)):
        v = section.get(key, False)
        if not (isinstance(v, bool) or (large_too and v == "large")):
            allowed = 'true, false or "large"' if large_too else "true or false"
            raise ValueError(f".{key}: expected {allowed}, got {v!r}")
    m = section.get("max_side")
    if m is not None and not (isinstance(m, int) and not isinstance(m, bool)
                              and m >= GRABCUT_SIDE):
        raise ValueError(f".max_side: expected an integer >= {GRABCUT_SIDE}, got {m!r}")
    large = section.get("large")
    if large is not None:
        if not isinstance(large, dict) or set(large) - {"sure_bg", "sure_fg", "iterations"}:
            raise ValueError(f".large: expected an object of sure_bg, sure_fg, iterations, "
                             f"got {large!r}")
        band({"sure_bg": section["sure_bg"], "sure_fg": section["sure_fg"], **large}, ".large")


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def card_depth_scale(card: dict):
    """The factor the card's depth calibration puts on predicted depth (1.0 without one;
    _check_card checks it)."""
    return card.get("depth_calibration", {}).get("scale", 1.0)


# The card's runtime.graph_optimization_level -> ONNX Runtime's (the names of its enum).
_LEVELS = {"disable": "ORT_DISABLE_ALL", "basic": "ORT_ENABLE_BASIC",
           "extended": "ORT_ENABLE_EXTENDED", "all": "ORT_ENABLE_ALL"}


def spinning_pays(threads: int) -> bool:
    """Whether ONNX Runtime's worker threads should spin between operators: only when each
    has a core to itself. On a busy machine a spinning worker burns the time slice that
    the thread it waits for needs: on the 2-core development machine, with two trainings
    running, 2 spinning threads took 55 ms a 128x128 image against 30 ms without spinning
    (docs/RESULTS.md, "Inference on ONNX Runtime's CPU provider"). Busy = the 1-minute
    load average plus our threads exceed the cores by half a core."""
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):
        return True
    return load + threads <= cpu_cores() + 0.5


def cpu_cores() -> int:
    """The CPU cores this process may run on (its affinity mask, else the machine's)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


# The graph's interface: image (N, 3, H, W) -> depth (N, 1, H, W), mask (N, 1, H, W),
# nocs (N, 3, H, W) (draco_cli.train.export).
_OUTPUTS = {"depth": 1, "mask": 1, "nocs": 3}


def mirror_average(depth, mask, nocs, m_depth, m_mask, m_nocs):
    """The network's maps of images averaged with those of their mirror images.

    depth, mask (N, 1, h, w) and nocs (N, 3, h, w): outputs for the images; m_*: for
    the same images mirrored left-right. Mirroring a photo mirrors the scene in the
    camera's y-z plane; for a left-right symmetric object (cars, airplanes) that is the
    same object with its canonical x negated, so the mirror's maps, flipped back, are a
    second estimate of the image's with NOCS x -> 1 - x (x is the object's left-right
    axis in the documented frame, docs/CONVENTIONS.md). Depth and mask probability are
    averaged; NOCS is weighted by each pass's mask probability, so that where only one
    pass sees the object its NOCS is kept. Returns depth, mask, nocs as given.
    """
    m_depth, m_mask, m_nocs = (a[..., ::-1] for a in (m_depth, m_mask, m_nocs))
    m_nocs = np.concatenate([1.0 - m_nocs[:, :1], m_nocs[:, 1:]], axis=1)
    weight = np.maximum(mask + m_mask, 1e-6)
    nocs = (mask * nocs + m_mask * m_nocs) / weight
    return 0.5 * (depth + m_depth), 0.5 * (mask + m_mask), nocs.astype(np.float32)


def _first_line(e: BaseException) -> str:
    text = str(e).strip().splitlines()
    return text[0][:300] if text else type(e).__name__


class Model:
    """An exported DRACO model on ONNX Runtime (CPU)."""

    def __init__(self, model: str = "car", threads: int = 0, flip: bool | None = None,
                 grabcut: bool | None = None, isolate: bool | None = None,
                 refine: bool | None = None):
        """threads: ONNX Runtime's intra-op threads, 0 = every core; more than the
        cores (cpu_cores()) are capped to them. The card's optional runtime section sets
        graph_optimization_level ("all" by default: the NCHWc layout), intra_op_threads
        (used when threads is 0; 0 = every core) and allow_spinning ("auto" by default:
        spinning_pays()). flip: average each image's maps with its mirror image's
        (mirror_average; twice the network's work); None = the card's test_time.flip.
        grabcut: snap each mask to its photo's colours (draco_cli.segment); None = the
        card's test_time.grabcut. isolate: predict the mask again with the background
        greyed (set_isolate); None = the card's test_time.isolate. refine: find the
        object first (predict's refine); None = the card's test_time.refine."""
        import onnxruntime as ort

        self.path, self.card = resolve(model)
        self.set_flip(flip)
        self.set_grabcut(grabcut)
        self.set_isolate(isolate)
        self.set_refine(refine)
        rt = self.card.get("runtime", {})
        opts = ort.SessionOptions()
        opts.graph_optimization_level = getattr(
            ort.GraphOptimizationLevel, _LEVELS[rt.get("graph_optimization_level", "all")])
        threads = threads or rt.get("intra_op_threads", 0)
        opts.intra_op_num_threads = min(threads, cpu_cores()) if threads > 0 else cpu_cores()
        spin = rt.get("allow_spinning", "auto")
        if spin == "auto":
            spin = spinning_pays(opts.intra_op_num_threads)
        opts.add_session_config_entry("session.intra_op.allow_spinning", "1" if spin else "0")
        if not files.verbose():
            opts.log_severity_level = 4        # fatal only: our errors are one line
        self.session = self._open_session(ort, opts, rt.get("graph_optimization_level", "all"))
        self._check_graph()
        size = self.card.get("input", {}).get("size") or [128, 128]
        self.size = (int(size[0]), int(size[1]))
        K = self.card.get("training_intrinsics")
        self.train_focal = float(np.asarray(K)[0, 0]) if K is not None else None
        self.nocs_trained = bool(self.card.get("outputs", {}).get("nocs", {}).get("trained"))
        # RANSAC inlier distance matched to this model's depth error (chosen on val; card).
        self.ransac_threshold = self.card.get("pose", {}).get("ransac_threshold")
        # Depth's factor on instances the model never saw (draco_cli.depth_calibration).
        self.depth_scale = float(card_depth_scale(self.card))

    def set_flip(self, flip: bool | None) -> None:
        """Whether to average with the mirror image: as asked, or (None) the card's choice,
        made on val. Mirroring needs the documented NOCS frame, where x is the object's
        left-right axis; a learned frame may have any axis there."""
        if flip is None:
            flip = bool(self.card.get("test_time", {}).get("flip", False))
        elif flip and not isinstance(self.card.get("outputs", {}).get("nocs", {}).get("frame"),
                                     dict):
            raise ModelError(f"{self.path}: --flip needs the documented NOCS frame folded into "
                             "the graph (draco export --frame-data); this model's is as learned")
        self.flip = bool(flip)

    def set_grabcut(self, grabcut: bool | None) -> None:
        """Whether to snap masks to the photo: as asked, or (None) the card's choice, made
        on val. The card's test_time.grabcut is false or its seed band {"sure_bg": p,
        "sure_fg": q} (draco_cli.segment.trimap; "relative": true reads it against each
        photo's highest probability); asked for on a card without one,
        segment.DEFAULT_BAND. self.grabcut: the band in use, or None."""
        from .segment import DEFAULT_BAND

        section = self.card.get("test_time", {}).get("grabcut") or None
        if grabcut is None:
            grabcut = section is not None
        self.grabcut = dict(section or DEFAULT_BAND) if grabcut else None

    def set_isolate(self, isolate: bool | None) -> None:
        """Whether a second pass runs on the photo with every pixel outside the first
        pass's foreground set to ISOLATION_GREY: as asked, or (None) the card's choice,
        made on val. Structure behind the object that the first pass joined to it
        (lettering on a wall) stands alone on grey and is let go. A model trained for
        that input (draco train --isolate; self.isolation_trained, read from its card)
        sees the photo greyed outside the first foreground widened by ISOLATION_KEEP, and
        its second pass's depth, mask and NOCS replace the first's; any other model keeps
        the first pass's maps and its foreground only what lies near the second's
        (segment.isolated)."""
        if isolate is None:
            isolate = bool(self.card.get("test_time", {}).get("isolate", False))
        self.isolate = bool(isolate)
        self.isolation_trained = float(self.card.get("training", {}).get("isolate") or 0) > 0

    def set_refine(self, refine: bool | None) -> None:
        """Whether predict finds the object first (a second pass on the crop around the
        first pass's mask) when not told: as asked, or (None) the card's choice, made on
        val (test_time.refine; off on a card without it)."""
        # Asked for, it crops every object found; the card's choice keeps its min_zoom.
        self._card_refines = refine is None
        if refine is None:
            refine = bool(self.card.get("test_time", {}).get("refine", False))
        self.refine = bool(refine)

    def _open_session(self, ort, opts, level: str):
        """The ONNX Runtime session: from this machine's cached optimised graph when there
        is one (loaded with optimisation off), else from the model, saving its optimised
        graph for the next process (draco_cli.graphcache)."""
        def session(path):
            with files.native_quiet():
                return ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])

        entry = graphcache.entry_path(self.card["sha256"], level, ort.__version__)
        if entry is not None and entry.is_file():
            chosen = opts.graph_optimization_level
            opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
            try:
                return session(entry)
            except Exception:     # damaged or foreign entry: rebuild it below
                graphcache.discard(entry)
                opts.graph_optimization_level = chosen
        tmp = graphcache.staging_path(entry) if entry is not None else None
        if tmp is not None:
            opts.optimized_model_filepath = str(tmp)
            try:
                made = session(self.path)
            except Exception:     # perhaps only the cache write failed: try without it
                opts.optimized_model_filepath = ""
                graphcache.discard(tmp)
            else:
                graphcache.publish(tmp, entry)
                return made
        try:
            return session(self.path)
        except Exception as e:   # onnxruntime's own exception classes (InvalidProtobuf, ...)
            raise ModelError(f"{self.path}: ONNX Runtime cannot load it "
                             f"({_first_line(e)}); the file is not a draco model") from None

    def _check_graph(self) -> None:
        """Refuse a graph without draco's interface (image -> depth, mask, nocs)."""
        inputs = self.session.get_inputs()
        outputs = {o.name: o for o in self.session.get_outputs()}
        problem = None
        if [i.name for i in inputs] != ["image"] or len(inputs[0].shape) != 4:
            problem = (f"inputs {[(i.name, i.shape) for i in inputs]}, expected image "
                       "(N, 3, H, W)")
        elif set(_OUTPUTS) - set(outputs):
            problem = (f"outputs {sorted(outputs)}, expected "
                       f"{', '.join(_OUTPUTS)}")
        else:
            for name, channels in _OUTPUTS.items():
                shape = outputs[name].shape
                if len(shape) != 4 or (isinstance(shape[1], int) and shape[1] != channels):
                    problem = f"output {name} has shape {shape}, expected (N, {channels}, H, W)"
                    break
        if problem:
            raise ModelError(f"{self.path}: not a draco model graph ({problem})")

    def _session_run(self, x: np.ndarray) -> list[np.ndarray]:
        """One ONNX Runtime call; its failures and wrong-shaped outputs as ModelError."""
        try:
            with files.native_quiet():
                outs = self.session.run(list(_OUTPUTS), {"image": x})
        except Exception as e:   # onnxruntime's exception classes
            raise ModelError(f"{self.path}: ONNX Runtime failed on a {x.shape[3]}x{x.shape[2]} "
                             f"input ({_first_line(e)})") from None
        n, _, h, w = x.shape
        for name, out in zip(_OUTPUTS, outs):
            want = (n, _OUTPUTS[name], h, w)
            if tuple(out.shape) != want:
                raise ModelError(f"{self.path}: output {name} has shape {tuple(out.shape)}, "
                                 f"expected {want}: not a draco model graph")
        return outs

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

    @property
    def min_zoom(self) -> float:
        """The least zoom (the photo's longer side over the crop's side) at which a found
        object gets its second pass when the card's test_time.refine decides (predict's
        refine=None on a Model made with refine=None; refine=True in either place crops
        every object found): the card's refine.min_zoom, else draco_cli.refine.MIN_ZOOM."""
        from . import refine

        return self._framing("min_zoom", {}, refine.MIN_ZOOM)

    def predict(self, images: list, focals: list[float | None] | None = None,
                batch: int = 8, refine: bool | None = None, boxes: list | None = None,
                margin: float | None = None, dy: float | None = None
                ) -> list[Maps]:
        """Maps for RGB images (H, W, 3) float in [0, 1], at each image's own size.

        focals: the focal length (pixels of that image) per image, to rescale
        depth from the training camera; None keeps the model's depth.
        Returns per image its Maps: depth (H, W), mask (H, W) probabilities,
        nocs (H, W, 3) (draco_cli.maps; ``maps["mask"]`` works too).

        refine: find the object first (the CLI's --refine; None: self.refine, the
        card's choice, for objects whose crop zooms at least self.min_zoom): a first pass
        on the
        whole photo, then a second on the square crop around the largest
        connected component of its mask > 0.5 (draco_cli.refine), pasted back;
        outside the crop, mask, NOCS and depth are 0 (the object is
        what the crop holds; blobs the first pass put elsewhere are dropped). A
        photo whose first-pass mask is empty keeps its first pass. boxes: per
        image an object box (x, y, w, h) inside the photo, or None; a given box
        replaces the first pass for that image (the crop is made from it in the
        same way), with or without refine. margin, dy: the crop's framing
        (default self.margin, self.dy; draco_cli.refine.square_crop). Refined
        images also get crop = (x0, y0, s, s), the square that was cut out (it
        may extend past the photo, where it is zero-padded).

        An image may also be a function of no arguments that returns it (a photo
        read from disk when needed): see predict_iter, which this runs.
        """
        return list(self.predict_iter(images, focals, batch, refine, boxes, margin, dy))

    def predict_iter(self, images: list, focals: list[float | None] | None = None,
                     batch: int = 8, refine: bool | None = None, boxes: list | None = None,
                     margin: float | None = None, dy: float | None = None
                     ) -> Iterator[Maps]:
        """predict(), one image's maps at a time, with bounded memory.

        Each image is an array or a function of no arguments returning it (read
        again for a second pass or the snap, unless it is the one loaded last, as
        a single image is); only the latest loaded image is held, and an image's
        full-size maps are made only when yielded. So a batch of large photos (8
        of 8000x6000) needs about the memory of one photo and its maps, not of
        the batch. The network sees the same batches as predict() and the results
        are the same, bit for bit.
        """
        from .refine import MIN_SIDE_FRACTION, check_inside, cut_out, mask_box, paste, square_crop
        from .segment import grabcut_foreground

        n = len(images)
        # The card's choice crops only objects it would zoom enough; asked for, every one.
        min_zoom = self.min_zoom if refine is None and self._card_refines else 0.0
        refine = self.refine if refine is None else refine
        focals = list(focals) if focals else [None] * n
        boxes = list(boxes) if boxes else [None] * n
        if len(focals) != n or len(boxes) != n:
            raise ValueError(f"{n} images, {len(focals)} focals, {len(boxes)} boxes")

        last: dict[int, np.ndarray] = {}

        def load(k: int) -> np.ndarray:
            # The latest image stays loaded: a single photo is decoded once, not again for
            # its second pass or its snap, and memory stays at one photo.
            if k not in last:
                last.clear()
                last[k] = images[k]() if callable(images[k]) else images[k]
            return last[k]

        sizes: list[tuple[int, int] | None] = [None] * n      # (W, H) per image
        first = [k for k in range(n) if boxes[k] is None]
        inputs = []
        for k in range(n):
            img = load(k)
            sizes[k] = (img.shape[1], img.shape[0])
            if boxes[k] is not None:
                check_inside(boxes[k], img.shape[1], img.shape[0])
            else:
                inputs.append(self._letterbox(img))
            del img
        small = dict(zip(first, self._infer(inputs, batch)))     # model-size outputs
        del inputs
        crops = {}
        if refine or len(first) < n:
            margin = self.margin if margin is None else margin
            for k in range(n):
                box = boxes[k]
                if box is None and refine:
                    box = mask_box(foreground(self._full(small[k], focals[k], "mask")))
                if box is not None:
                    W, H = sizes[k]
                    crop = square_crop(box, margin, round(MIN_SIDE_FRACTION * max(W, H)),
                                       self.dy if dy is None else dy)
                    # A found object already framed as the network saw it in training
                    # (zoom under min_zoom) keeps its first pass; a given box always crops.
                    if boxes[k] is not None or max(W, H) >= min_zoom * crop[2]:
                        crops[k] = crop
        order = sorted(crops)
        # The focal in photo pixels is the crop's too (a crop moves the principal point
        # only); the crop's letterbox scale then gives its depth the right scale.
        second = dict(zip(order, self._infer(
            [self._letterbox(cut_out(load(k), crops[k])) for k in order], batch)))
        for k in range(n):
            if k in crops:
                W, H = sizes[k]
                raw = second.pop(k)
                out = Maps(*(paste(self._full(raw, focals[k], key), crops[k], W, H)
                             for key in ("depth", "mask", "nocs")), crop=crops[k])
            else:
                raw = small.pop(k)
                out = Maps(*(self._full(raw, focals[k], key) for key in ("depth", "mask", "nocs")))
            small.pop(k, None)
            if self.grabcut is not None:
                out.snapped = grabcut_foreground(load(k), out.mask, **self.grabcut)
            if self.isolate:
                out = self._isolated(load(k), out, focals[k])
            yield out

    def _isolated(self, img: np.ndarray, out: Maps, focal: float | None) -> Maps:
        """The maps of the isolating pass (set_isolate) for img (H, W, 3) and its first
        pass's maps out: the photo greyed outside out.foreground (widened for a model
        trained for it), through out.crop's square when a second pass cut one."""
        from .refine import cut_out, paste
        from .segment import grabcut_foreground, isolated, widened

        keep = out.foreground
        if not keep.any():
            return out
        # The second pass's letterbox (of the photo, or of the crop's square) is known
        # before the grey image is: it gives the radius in photo pixels first.
        box = Letterbox.fit(*(img.shape[1::-1] if out.crop is None else out.crop[2:]),
                            *self.size)
        radius = int(np.ceil(ISOLATION_KEEP / box.scale))     # network pixels -> photo pixels
        if self.isolation_trained:
            keep = widened(keep, radius)
        grey = isolation_backdrop(img, keep)
        x = box.forward(grey if out.crop is None else cut_out(grey, out.crop))
        raw = self._infer([(x, box)], 1)[0]
        maps = [self._full(raw, focal, key) for key in ("depth", "mask", "nocs")]
        if out.crop is not None:
            maps = [paste(m, out.crop, img.shape[1], img.shape[0]) for m in maps]
        mask = maps[1]
        second = (grabcut_foreground(grey, mask, **self.grabcut) if self.grabcut is not None
                  else foreground(mask))
        if self.isolation_trained:
            return Maps(*maps, crop=out.crop, snapped=second & keep)
        return Maps(out.depth, out.mask, out.nocs, crop=out.crop,
                    snapped=isolated(keep, second, radius))

    def _letterbox(self, img: np.ndarray) -> tuple[np.ndarray, Letterbox]:
        """The network's input (h, w, 3) of one image, and how it was letterboxed."""
        box = Letterbox.fit(img.shape[1], img.shape[0], *self.size)
        return box.forward(img), box

    def _infer(self, inputs: list, batch: int) -> list[dict]:
        """The network on letterboxed inputs, in batches: per input its model-size
        depth (h, w), mask (h, w), nocs (h, w, 3) and letterbox."""
        results = []
        for b in range(0, len(inputs), batch):
            part = inputs[b:b + batch]
            x = np.stack([xi for xi, _ in part]).transpose(0, 3, 1, 2).astype(np.float32)
            if self.flip:       # the mirror images in the same call: one batch of 2n
                outs = self._session_run(np.concatenate([x, x[..., ::-1]]))
                depth, mask, nocs = mirror_average(*(o[:len(x)] for o in outs),
                                                   *(o[len(x):] for o in outs))
            else:
                depth, mask, nocs = self._session_run(x)
            for k, (_, box) in enumerate(part):
                results.append({"depth": depth[k, 0], "mask": mask[k, 0],
                                "nocs": nocs[k].transpose(1, 2, 0), "box": box})
        return results

    def _full(self, raw: dict, focal: float | None, key: str) -> np.ndarray:
        """One model-size output of _infer mapped back to its image's pixels."""
        box = raw["box"]
        if key == "nocs":
            return box.backward(raw["nocs"], cv2.INTER_NEAREST)
        out = box.backward(raw[key])
        if key == "depth":
            if focal is not None and self.train_focal:
                out = out * (focal * box.scale / self.train_focal)
            if self.depth_scale != 1.0:
                out = out * self.depth_scale
        return out
