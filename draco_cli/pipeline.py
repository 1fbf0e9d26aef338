"""What `draco predict`, `draco pose` and `draco fuse` do, as functions for Python users.

The CLI commands parse their options, call these and print; the same photo
gives the same maps, pose and cloud either way. Errors a user can fix are
DracoError subclasses with a one-line message (draco_cli.errors).

    from draco_cli.pipeline import predict_maps, pose_from_photo, fuse_views
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Callable, Iterator, Sequence

import numpy as np

from . import files
from .conventions import NOCS_CENTRE, valid_nocs
from .geometry.intrinsics import Intrinsics, IntrinsicsError, load_intrinsics
from .files import read_photo
from .maps import Maps
from .geometry.pose import THRESHOLD, Pose, PoseAlternative, correspondences, estimate_pose, rescale
from .refine import Box, BoxError, check_inside, parse_box, resolve_refine
from .runtime import Model, ModelError

PathLike = str | os.PathLike


def load_model(model: str | Model = "car", threads: int = 0, flip: bool | None = None,
               grabcut: bool | None = None, isolate: bool | None = None) -> Model:
    """A Model from a shipped name or .onnx path (a Model is returned as it is; flip,
    grabcut and isolate None keep its setting, else set it)."""
    if isinstance(model, Model):
        if flip is not None:
            model.set_flip(flip)
        if grabcut is not None:
            model.set_grabcut(grabcut)
        if isolate is not None:
            model.set_isolate(isolate)
        return model
    return Model(model, threads, flip, grabcut, isolate)


def require_nocs(net: Model, advice: str) -> None:
    """ModelError unless the model's NOCS head was trained (a stage-1 model's was not)."""
    if not net.nocs_trained:
        raise ModelError(f"{net.path.name}: this model has no trained NOCS head (stage-1 "
                         f"model); {advice}")


def as_box(box: Box | str | None, option: str = "--box") -> Box | None:
    """A box (x, y, w, h) given as a tuple or as 'x,y,w,h' text; BoxError if malformed."""
    return parse_box(box, option) if isinstance(box, str) else box


# ---------------------------------------------------------------- predict
@dataclass
class Prediction:
    """One photo of predict_maps: its maps, or why it was skipped.

    size (W, H) of the photo (or of its --crop part); seconds: this photo's
    share of the network's time; batch: which network batch it was in.
    """

    path: Path
    maps: Maps | None = None
    size: tuple[int, int] | None = None
    seconds: float = 0.0
    batch: int = 0
    error: str | None = None


def read_part(path: PathLike, crop: Box | None = None) -> np.ndarray:
    """The photo (H, W, 3) float32 in [0, 1], cut to the crop box (x, y, w, h) when given."""
    img = read_photo(path)
    if crop is not None:
        x, y, w, h = crop
        if x + w > img.shape[1] or y + h > img.shape[0]:
            raise files.DracoIOError(f"{path}: --crop {x},{y},{w},{h} lies outside the "
                                     f"{img.shape[1]}x{img.shape[0]} image")
        img = np.ascontiguousarray(img[y:y + h, x:x + w])
    return img


def _focal(cam: Intrinsics | None, img: np.ndarray, crop: Box | None) -> float | None:
    """The photo's focal length in its pixels (None: keep the model's depth)."""
    if cam is None:
        return None
    return (cam.for_image(img.shape[1], img.shape[0]) if crop is None else cam.cropped(*crop)).fx


def predict_maps(photos: Sequence[PathLike], model: str | Model = "car", *,
                 intrinsics: str | Intrinsics | None = None, crop: Box | str | None = None,
                 box: Box | str | None = None, refine: bool | None = None, batch: int = 8,
                 threads: int = 0, flip: bool | None = None, grabcut: bool | None = None,
                 isolate: bool | None = None,
                 on_read: Callable[[Path, np.ndarray], None] | None = None
                 ) -> Iterator[Prediction]:
    """Maps of each photo, one Prediction at a time, in the photos' order per batch.

    A photo that cannot be read (or that the box or crop does not fit) comes
    back with .error and no maps; skipped photos of a batch come before its
    maps. Photos are read when needed and not kept (Model.predict_iter), so
    memory is that of one photo and its maps. on_read(path, photo) sees each
    photo (H, W, 3) float once, as it is read. intrinsics rescale the depth to
    the photos' camera; crop (x, y, w, h) treats that part as the photo; box is
    the object's box (runs the crop pass); flip: average with the mirror image,
    grabcut: snap the mask to the photo, isolate: the mask again with the background
    greyed (Model; None = the model card's choice).
    """
    crop, box = as_box(crop, "--crop"), as_box(box)
    refine = resolve_refine(refine, box)
    net = load_model(model, threads, flip, grabcut, isolate)
    cam = load_intrinsics(intrinsics) if isinstance(intrinsics, str) else intrinsics
    paths = [Path(p) for p in photos]
    for b, start in enumerate(range(0, len(paths), batch)):
        chunk, sizes, focals = [], [], []
        for path in paths[start:start + batch]:
            try:
                img = read_part(path, crop)
                if box is not None:
                    try:
                        check_inside(box, img.shape[1], img.shape[0])
                    except BoxError as e:
                        raise files.DracoIOError(f"{path}: {e}") from None
                focals.append(_focal(cam, img, crop))
                if on_read is not None:
                    on_read(path, img)
            except (files.DracoIOError, IntrinsicsError) as e:
                yield Prediction(path, error=str(e))
                continue
            chunk.append(path)
            sizes.append((img.shape[1], img.shape[0]))
            del img
        maps = net.predict_iter([partial(read_part, p, crop) for p in chunk], focals, batch,
                                refine=refine, boxes=[box] * len(chunk))
        for path, size in zip(chunk, sizes):
            t0 = time.perf_counter()
            m = next(maps)
            yield Prediction(path, m, size, time.perf_counter() - t0, b)


# ---------------------------------------------------------------- pose
@dataclass
class PoseRecord:
    """The pose of the object in one photo and how it was found (draco pose's JSON).

    predicted: which maps the model gave ("mask", "nocs", "depth"); K (3, 3) the
    photo's intrinsics; crop the second pass's square, if one ran; depth_calibration the
    factor the model card applied to its predicted depth (None: depth given). ambiguous and
    alternatives: the pose's (Pose.ambiguous: another pose far from this one that the
    maps support nearly as well).
    """

    image: Path
    pose: Pose
    units: str
    predicted: list[str]
    ransac_threshold: float
    K: np.ndarray
    crop: tuple[int, int, int, int] | None = None
    depth_calibration: float | None = None

    @property
    def ambiguous(self) -> bool:
        return self.pose.ambiguous

    @property
    def alternatives(self) -> list[PoseAlternative]:
        return self.pose.alternatives

    def to_json(self) -> dict:
        """The pose JSON of draco pose (docs/CONVENTIONS.md, Files)."""
        return {"image": str(self.image), **self.pose.to_json(), "units": self.units,
                "predicted": self.predicted, "ransac_threshold": self.ransac_threshold,
                "crop": list(self.crop) if self.crop is not None else None,
                "depth_calibration": self.depth_calibration, "intrinsics": self.K.tolist()}


def find_depth_scale(depth_path: Path) -> float | None:
    """depth_scale from a <depth>.json sidecar or a draco dataset.json above the file."""
    for cand in depth_scale_files(depth_path):
        if cand.is_file():
            try:
                scale = files.read_json(cand).get("depth_scale")
            except (files.DracoIOError, AttributeError):
                continue
            if isinstance(scale, (int, float)) and scale > 0:
                return float(scale)
    return None


def depth_scale_files(depth_path: Path) -> list[Path]:
    """Where find_depth_scale looks, in order."""
    return [depth_path.with_suffix(".json"), depth_path.parent / "dataset.json",
            depth_path.parent.parent / "dataset.json"]


def _read_given(image: Path, size: tuple[int, int], nocs, mask, depth, depth_scale):
    """The maps given as files, each checked to have the photo's size (W, H)."""
    def same_size(path, arr):      # checked before any map is combined with another
        if arr.shape[:2] != (size[1], size[0]):
            raise files.DracoIOError(f"{path}: is {arr.shape[1]}x{arr.shape[0]}, the image "
                                     f"{image} is {size[0]}x{size[1]}; give maps of the "
                                     "photo's size")
        return arr

    n = same_size(nocs, files.read_nocs(nocs)) if nocs is not None else None
    m = same_size(mask, files.read_mask(mask)) if mask is not None else None
    d = None
    if depth is not None:
        if depth.suffix.lower() != ".npy" and depth_scale is None:
            depth_scale = find_depth_scale(depth)
            if depth_scale is None:
                raise files.DracoIOError(f"{depth}: --depth-scale is needed for a depth PNG")
        d = same_size(depth, files.read_depth(depth, depth_scale))
    return n, m, d


def pose_from_photo(image: PathLike, intrinsics: str | Intrinsics, *,
                    nocs: PathLike | None = None, mask: PathLike | None = None,
                    depth: PathLike | None = None, depth_scale: float | None = None,
                    object_size: float | None = None, image_id: int | None = None,
                    threshold: float | None = None, seed: int = 0,
                    model: str | Model = "car", box: Box | str | None = None,
                    refine: bool | None = None, threads: int = 0,
                    flip: bool | None = None, grabcut: bool | None = None,
                    isolate: bool | None = None) -> PoseRecord:
    """The 7-DoF pose and size of the object in a photo (Umeyama inside RANSAC).

    Maps not given as files (nocs, mask, depth) are predicted by the model;
    the mask defaults to the model's, or to NOCS > 0 when a NOCS map is given.
    threshold: RANSAC inlier distance (fraction of the object's size; default
    the model card's for predicted depth, else pose.THRESHOLD); object_size
    fixes the scale to a known diagonal.
    """
    image = Path(image)
    nocs, mask, depth = (Path(p) if p is not None else None for p in (nocs, mask, depth))
    box = as_box(box)
    refine = resolve_refine(refine, box)
    photo = read_photo(image)
    h, w = photo.shape[:2]
    cam = (load_intrinsics(intrinsics, image_id) if isinstance(intrinsics, str)
           else intrinsics).for_image(w, h)
    # The maps given are read (and checked) before the model runs.
    n, m, d = _read_given(image, (w, h), nocs, mask, depth, depth_scale)
    predicted, crop = [], None
    if nocs is None or depth is None:
        net = load_model(model, threads, flip, grabcut, isolate)
        if nocs is None:
            require_nocs(net, "pass --nocs or use the full model")
        maps = net.predict([photo], [cam.fx], refine=refine, boxes=[box])[0]
        crop = maps.crop
    del photo
    if nocs is None:
        n = maps.nocs
    if mask is None:
        m = maps.pose_pixels if nocs is None else valid_nocs(n)
        predicted += ["mask"] if nocs is None else []
    predicted += ["nocs"] if nocs is None else []
    calibration = None
    if depth is None:
        d = np.where(m, maps.depth, 0.0)
        predicted.append("depth")
        calibration = net.depth_scale
        # Predicted depth is noisier than a sensor's: the model's own inlier distance.
        threshold = threshold or net.ransac_threshold
    threshold = threshold or THRESHOLD
    result = _fit_pose(n, m, d, cam.K, threshold, seed, (mask or nocs or image, depth or image))
    if object_size is not None:
        result = rescale(result, object_size)
    units = ("object size given" if object_size else
             "model depth (training scene units)" if "depth" in predicted else "depth map units")
    return PoseRecord(image, result, units, predicted, threshold, cam.K, crop, calibration)


def _fit_pose(n, m, d, K, threshold, seed, names) -> Pose:
    """estimate_pose on the object pixels; names: the files blamed for no mask, no depth."""
    if not m.any():
        raise files.DracoIOError(f"{names[0]}: the mask is empty")
    src, dst = correspondences(n, m, d, K)
    if len(src) < 10:
        raise files.DracoIOError(f"{names[1]}: only {len(src)} object pixels have a valid depth")
    return estimate_pose(src, dst, threshold=threshold, seed=seed)


def pose_overlay(record: PoseRecord) -> np.ndarray:
    """The photo (H, W, 3) uint8 with the pose's 3D box and axes drawn."""
    from .viz import draw_pose

    rgb = (read_photo(record.image) * 255 + 0.5).astype(np.uint8)
    return draw_pose(rgb, record.K, record.pose)


# ---------------------------------------------------------------- fuse
@dataclass
class Cloud:
    """A fused point cloud: points (N, 3) float32 (NOCS cube, or scene units with a
    scale), colours (N, 3) in 0..1, fuse's statistics, and the views skipped and why."""

    points: np.ndarray
    colors: np.ndarray
    stats: dict
    skipped: list[str] = field(default_factory=list)


def fuse_views(views: Sequence[PathLike | "ViewFiles"], model: str | Model = "car", *,
               color: str = "rgb", voxel: float | None = None, min_views: int = 1,
               clean: bool = True, scale: float | None = None, box: Box | str | None = None,
               refine: bool | None = None, batch: int = 8, threads: int = 0,
               flip: bool | None = None, grabcut: bool | None = None,
               isolate: bool | None = None,
               on_skip: Callable[[str], None] | None = None,
               progress: Callable[[int, int], None] | None = None) -> Cloud:
    """One point cloud from several views: the union of their NOCS points, cleaned.

    views: *.nocs.png maps (siblings *.mask.png / *.rgb.png are used), photos
    (the model predicts their maps), folders or glob patterns, or ViewFiles.
    A view that cannot be used is skipped (on_skip(message)); none usable is a
    DracoIOError. color "rgb" (the photo's) or "nocs". scale: points written
    as (p - 0.5) * scale (scene units) instead of the unit cube.
    """
    from .fuse import ViewFiles, collect_views, fuse as fuse_points, view_points

    views = list(views)
    items = views if all(isinstance(v, ViewFiles) for v in views) else \
        collect_views([str(v) for v in views])
    if not items:
        raise files.DracoIOError(f"{' '.join(map(str, views))}: no NOCS maps or photos found")
    box = as_box(box)
    resolve_refine(refine, box)     # refused before the model is loaded
    photos = [v for v in items if v.nocs is None]
    net = None
    if photos:
        net = load_model(model, threads, flip, grabcut, isolate)
        require_nocs(net, "fusing photos needs the full model, or pass *.nocs.png maps")
    points, colors, skipped = [], [], []

    def skip(err) -> None:
        skipped.append(str(err))
        if on_skip is not None:
            on_skip(str(err))

    def add(view, pts, cols) -> None:
        if not len(pts):
            raise files.DracoIOError(f"{view.path}: no object pixels (empty mask)")
        points.append(pts)
        colors.append(cols)

    done = 0

    def take(view, get) -> None:     # one view's points, or why it is skipped
        nonlocal done
        try:
            add(view, *get())
        except files.DracoIOError as e:
            skip(e)
        done += 1
        if progress is not None:
            progress(done, len(items))

    for view in (v for v in items if v.nocs is not None):
        take(view, partial(view_points, view, color))
    for pred in predict_maps([v.rgb for v in photos], net, box=box, refine=refine,
                             batch=batch) if photos else ():
        take(pred, partial(_photo_points, pred, color))
    if not points:      # every view rejected: bad input
        raise files.DracoIOError(skipped[0] if len(items) == 1
                                 else f"no usable view among {len(items)}")
    P, C, stats = fuse_points(points, colors, voxel, min_views, clean)
    if scale is not None:
        P = (P - NOCS_CENTRE) * scale
    return Cloud(P, C, stats, skipped)


def _photo_points(pred: Prediction, color: str) -> tuple[np.ndarray, np.ndarray]:
    """NOCS points (N, 3) of a predicted photo's object and their colours (N, 3)."""
    from .fuse import masked_points

    if pred.error is not None:
        raise files.DracoIOError(pred.error)
    m = pred.maps
    return masked_points(m.nocs, m.foreground, read_photo(pred.path) if color == "rgb" else None)
