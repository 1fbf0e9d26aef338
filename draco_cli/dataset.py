"""The "draco-synth/1" dataset format: loading and validation (docs/DATASET.md).

    ROOT/dataset.json                 format, category, image_size, depth_scale,
                                      keypoint_names, instances, splits, generator
    ROOT/<instance>/instance.json     keypoints_nocs (K x 3), diagonal, params
    ROOT/<instance>/cameras.json      K and, per view, T_world_cam and keypoints
    ROOT/<instance>/NNN.rgb.png | NNN.mask.png | NNN.depth.png | NNN.nocs.png

Training reads rgb, mask, K, poses and keypoints; depth and NOCS are for
evaluation only and may be missing. Every problem is reported as
``<file>: <field>: <what is wrong>``.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import files
from .errors import DracoError

FORMAT = "draco-synth/1"


class DatasetError(DracoError):
    """A dataset that does not follow the format; the message names file and field."""


def view_stem(index: int) -> str:
    return f"{index:03d}"


@dataclass
class DatasetInfo:
    root: Path
    category: str
    width: int
    height: int
    depth_scale: float
    keypoint_names: list[str]
    instances: list[str]
    splits: dict[str, list[str]]
    meta: dict[str, Any]

    @property
    def reference_focal(self) -> float | None:
        """fx of dataset.json's K: the camera depth is predicted for (None: not given).

        With per-instance cameras (randomized framing), a network predicts
        depth as seen by this camera; depth for a view's own camera is that
        times fx_view / fx_ref (docs/DATASET.md).
        """
        K = self.meta.get("K")
        return float(np.asarray(K, float)[0, 0]) if K is not None else None

    def split(self, name: str) -> list[str]:
        if name not in self.splits:
            raise DatasetError(f"{self.root / 'dataset.json'}: splits: no split named {name!r} "
                               f"(has {', '.join(self.splits)})")
        return self.splits[name]


@dataclass
class InstanceData:
    """One instance's views as arrays. V views, K keypoints, H x W images."""

    name: str
    K: np.ndarray               # (3, 3)
    T_world_cam: np.ndarray     # (V, 4, 4)
    keypoints: np.ndarray       # (V, K, 3) u, v, visible
    keypoints_nocs: np.ndarray  # (K, 3)
    diagonal: float
    rgb: np.ndarray             # (V, H, W, 3) uint8
    mask: np.ndarray            # (V, H, W) bool
    depth: np.ndarray | None    # (V, H, W) float32, evaluation only
    nocs: np.ndarray | None     # (V, H, W, 3) float32, evaluation only
    params: dict[str, Any]
    bbox_extent: np.ndarray | None = None   # (3,) box size in scene units, evaluation only


# ---------------------------------------------------------------- validation helpers
def _field(obj: dict, key: str, where: str, kind=None):
    if not isinstance(obj, dict) or key not in obj:
        raise DatasetError(f"{where}: {key}: missing")
    value = obj[key]
    if kind is not None and not isinstance(value, kind):
        names = kind.__name__ if isinstance(kind, type) else "/".join(k.__name__ for k in kind)
        raise DatasetError(f"{where}: {key}: expected {names}, got {type(value).__name__}")
    return value


def _matrix(value, shape: tuple[int, ...], where: str, key: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise DatasetError(f"{where}: {key}: expected numbers of shape {shape}") from None
    if arr.shape != shape:
        raise DatasetError(f"{where}: {key}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise DatasetError(f"{where}: {key}: holds non-finite numbers")
    return arr


def _check_K(K: np.ndarray, where: str, width: int, height: int) -> None:
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        raise DatasetError(f"{where}: K: focal lengths must be positive")
    if not (-0.5 <= K[0, 2] <= width - 0.5 and -0.5 <= K[1, 2] <= height - 0.5):
        raise DatasetError(f"{where}: K: principal point lies outside the {width}x{height} image")


def _check_pose(T: np.ndarray, where: str, key: str) -> None:
    R = T[:3, :3]
    if not np.allclose(T[3], [0, 0, 0, 1], atol=1e-6):
        raise DatasetError(f"{where}: {key}: last row must be [0, 0, 0, 1]")
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-4) or np.linalg.det(R) < 0:
        raise DatasetError(f"{where}: {key}: rotation part is not a rotation matrix")


# ---------------------------------------------------------------- loading
def load_dataset(root: str | os.PathLike) -> DatasetInfo:
    """Read and validate ROOT/dataset.json (not the instances: see load_instance)."""
    root = Path(root)
    where = str(root / "dataset.json")
    if not root.is_dir():
        raise DatasetError(f"{root}: not a folder")
    try:
        meta = files.read_json(root / "dataset.json")
    except files.DracoIOError as e:
        raise DatasetError(str(e)) from None
    if not isinstance(meta, dict):
        raise DatasetError(f"{where}: expected a JSON object")
    fmt = _field(meta, "format", where, str)
    if fmt != FORMAT:
        raise DatasetError(f"{where}: format: expected {FORMAT!r}, got {fmt!r}")
    category = _field(meta, "category", where, str)
    size = _field(meta, "image_size", where, list)
    if len(size) != 2 or not all(isinstance(v, int) and v > 0 for v in size):
        raise DatasetError(f"{where}: image_size: expected [width, height], positive integers")
    depth_scale = _field(meta, "depth_scale", where, (int, float))
    if not depth_scale > 0:
        raise DatasetError(f"{where}: depth_scale: must be positive")
    names = _field(meta, "keypoint_names", where, list)
    instances = _field(meta, "instances", where, list)
    if not instances or not all(isinstance(n, str) and n and "/" not in n for n in instances):
        raise DatasetError(f"{where}: instances: expected a non-empty list of folder names")
    if len(set(instances)) != len(instances):
        raise DatasetError(f"{where}: instances: names repeat")
    splits = _field(meta, "splits", where, dict)
    known = set(instances)
    for split, members in splits.items():
        if not isinstance(members, list) or not set(members) <= known:
            raise DatasetError(f"{where}: splits.{split}: must list instances named in 'instances'")
    return DatasetInfo(root, category, int(size[0]), int(size[1]), float(depth_scale),
                       [str(n) for n in names], list(instances), dict(splits), meta)


def load_cameras(info: DatasetInfo, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K (3, 3), T_world_cam (V, 4, 4), keypoints (V, K, 3) of one instance, validated."""
    path = info.root / name / "cameras.json"
    where = str(path)
    try:
        cams = files.read_json(path)
    except files.DracoIOError as e:
        raise DatasetError(str(e)) from None
    K = _matrix(_field(cams, "K", where), (3, 3), where, "K")
    _check_K(K, where, info.width, info.height)
    views = _field(cams, "views", where, list)
    if not views:
        raise DatasetError(f"{where}: views: empty")
    _check_view_count(path.parent, len(views), where)
    n_kp = len(info.keypoint_names)
    poses, kps = [], []
    for i, view in enumerate(views):
        key = f"views[{i}].T_world_cam"
        T = _matrix(_field(view, "T_world_cam", f"{where}: views[{i}]"), (4, 4), where, key)
        _check_pose(T, where, key)
        kp = _matrix(_field(view, "keypoints", f"{where}: views[{i}]"), (n_kp, 3), where,
                     f"views[{i}].keypoints")
        if not np.isin(kp[:, 2], (0, 1)).all():
            raise DatasetError(f"{where}: views[{i}].keypoints: visibility must be 0 or 1")
        poses.append(T)
        kps.append(kp)
    return K, np.array(poses), np.array(kps)


@dataclass
class KeypointSet:
    """Every view's 2D keypoints of some instances, without images (what C3DPO reads)."""

    K: np.ndarray            # (N, 3, 3)
    T_world_cam: np.ndarray  # (N, 4, 4)
    keypoints: np.ndarray    # (N, K, 3) u, v, visible
    instance: np.ndarray     # (N,) index into names
    view: np.ndarray         # (N,) view index within the instance
    names: list[str]
    keypoints_nocs: np.ndarray | None = None  # (len(names), K, 3), evaluation only


def load_keypoints(info: DatasetInfo, names: list[str], *, ground_truth: bool = False
                   ) -> KeypointSet:
    """Cameras and keypoints of the named instances; ``ground_truth`` adds keypoints_nocs."""
    Ks, Ts, kps, inst, view, kp_nocs = [], [], [], [], [], []
    for i, name in enumerate(names):
        K, T, kp = load_cameras(info, name)
        Ks.append(np.repeat(K[None], len(T), 0))
        Ts.append(T)
        kps.append(kp)
        inst.append(np.full(len(T), i))
        view.append(np.arange(len(T)))
        if ground_truth:
            ipath = info.root / name / "instance.json"
            try:
                meta = files.read_json(ipath)
            except files.DracoIOError as e:
                raise DatasetError(str(e)) from None
            kp_nocs.append(_matrix(_field(meta, "keypoints_nocs", str(ipath)),
                                   (len(info.keypoint_names), 3), str(ipath), "keypoints_nocs"))
    return KeypointSet(np.concatenate(Ks), np.concatenate(Ts), np.concatenate(kps),
                       np.concatenate(inst), np.concatenate(view), list(names),
                       np.array(kp_nocs) if ground_truth else None)


def load_instance(info: DatasetInfo, name: str, *, ground_truth: bool = True) -> InstanceData:
    """Load one instance's arrays; ``ground_truth`` also reads depth and NOCS if present."""
    if name not in info.instances:
        raise DatasetError(f"{info.root / 'dataset.json'}: instances: no instance {name!r}")
    folder = info.root / name
    if not folder.is_dir():
        raise DatasetError(f"{folder}: instance folder missing (listed in dataset.json)")
    ipath = folder / "instance.json"
    try:
        inst = files.read_json(ipath)
    except files.DracoIOError as e:
        raise DatasetError(str(e)) from None
    kp_nocs = _matrix(_field(inst, "keypoints_nocs", str(ipath)),
                      (len(info.keypoint_names), 3), str(ipath), "keypoints_nocs")
    diagonal = float(_field(inst, "diagonal", str(ipath), (int, float)))
    if not (np.isfinite(diagonal) and diagonal > 0):
        raise DatasetError(f"{ipath}: diagonal: must be a positive number, got {diagonal}")
    K, poses, kps = load_cameras(info, name)
    rgbs, masks, depths, nocss = [], [], [], []
    have_gt = ground_truth
    for i in range(len(poses)):
        stem = folder / view_stem(i)
        rpath = stem.with_name(f"{stem.name}.rgb.png")
        rgb = _read(lambda p: files.read_image(p, keep_depth=True), rpath)
        if rgb.dtype != np.uint8:
            raise DatasetError(f"{rpath}: RGB is {rgb.dtype.itemsize * 8}-bit, the format's "
                               "is 8-bit (docs/DATASET.md)")
        _check_size(rgb, info, rpath)
        mask = _read(lambda p: files.read_mask(p, strict=True),
                     stem.with_name(f"{stem.name}.mask.png"))
        _check_size(mask, info, stem.with_name(f"{stem.name}.mask.png"))
        rgbs.append(rgb)
        masks.append(mask)
        dpath = stem.with_name(f"{stem.name}.depth.png")
        npath = stem.with_name(f"{stem.name}.nocs.png")
        if have_gt and dpath.exists() and npath.exists():
            depth = _read(lambda p: files.read_depth(p, info.depth_scale), dpath)
            _check_size(depth, info, dpath)
            nocs = _read(lambda p: files.read_nocs(p, bits=16), npath)
            _check_size(nocs, info, npath)
            depths.append(depth)
            nocss.append(nocs)
        else:
            have_gt = False
    return InstanceData(
        name=name, K=K, T_world_cam=poses, keypoints=kps, keypoints_nocs=kp_nocs,
        diagonal=diagonal, rgb=np.array(rgbs), mask=np.array(masks),
        depth=np.array(depths) if have_gt else None, nocs=np.array(nocss) if have_gt else None,
        params=dict(inst.get("params", {})),
        bbox_extent=np.asarray(inst["bbox_extent"], float) if "bbox_extent" in inst else None)


def _check_view_count(folder: Path, n_views: int, where: str) -> None:
    """Refuse a cameras.json that lists fewer views than the folder holds images of."""
    if not (folder / f"{view_stem(n_views)}.rgb.png").exists():
        return
    extra = n_views
    while (folder / f"{view_stem(extra)}.rgb.png").exists():
        extra += 1
    raise DatasetError(f"{where}: views: lists {n_views} views, but the folder holds "
                       f"{extra} ({view_stem(n_views)}.rgb.png to {view_stem(extra - 1)}.rgb.png "
                       "have no camera)")


def check_instances(info: DatasetInfo, quick: bool = False):
    """Validate every instance as `draco inspect` does (every file and field; ``quick``:
    cameras.json only); yields (name, T_world_cam (V, 4, 4), keypoints (V, K, 3)) of each."""
    for name in info.instances:
        if quick:
            _, poses, kps = load_cameras(info, name)
        else:
            data = load_instance(info, name)
            poses, kps = data.T_world_cam, data.keypoints
        yield name, poses, kps


def _read(reader, path: Path):
    try:
        return reader(path)
    except files.DracoIOError as e:
        raise DatasetError(str(e)) from None


def _check_size(arr: np.ndarray, info: DatasetInfo, path: Path) -> None:
    if arr.shape[:2] != (info.height, info.width):
        raise DatasetError(f"{path}: image is {arr.shape[1]}x{arr.shape[0]}, dataset.json "
                           f"image_size says {info.width}x{info.height}")


# ---------------------------------------------------------------- writing
def round_list(a, nd: int = 8) -> list:
    """Nested lists of floats rounded to nd decimals (compact, reproducible JSON)."""
    return np.round(np.asarray(a, float), nd).tolist()


def write_view(folder: str | os.PathLike, index: int, rgb: np.ndarray, mask: np.ndarray,
               depth: np.ndarray | None = None, nocs: np.ndarray | None = None,
               depth_scale: float = 1e-4, fast: bool = False, atomic: bool = True) -> None:
    """Write one view's images: rgb (H, W, 3) uint8, mask (H, W) bool, and optionally
    depth (H, W) float z-depth in scene units and nocs (H, W, 3) in [0, 1].

    ``atomic=False`` writes in place: for a folder that is itself renamed into
    place when complete, as `draco render` does.
    """
    folder = Path(folder)
    stem = view_stem(index)
    # One stderr redirect for the four encodes rather than one each (six system calls each).
    with files.native_quiet():
        encoded = {f"{stem}.rgb.png": files.encode_png(rgb, fast=fast),
                   f"{stem}.mask.png": files.encode_png(files.encode_mask(mask), fast=fast)}
        if depth is not None:
            encoded[f"{stem}.depth.png"] = files.encode_png(files.encode_depth(depth, depth_scale),
                                                            fast=fast)
        if nocs is not None:
            encoded[f"{stem}.nocs.png"] = files.encode_png(files.encode_nocs(nocs, mask), fast=fast)
    for name, data in encoded.items():
        if atomic:
            files.atomic_write_bytes(folder / name, data)
        else:
            (folder / name).write_bytes(data)


def write_cameras(folder: str | os.PathLike, K: np.ndarray, image_size: tuple[int, int],
                  T_world_cam: np.ndarray, keypoints: np.ndarray) -> None:
    """cameras.json: K (3, 3), T_world_cam (V, 4, 4), keypoints (V, K, 3) as u, v, visible."""
    views = [{"index": v, "T_world_cam": round_list(T),
              "keypoints": [[round(float(a), 4), round(float(b), 4), int(c)] for a, b, c in kp]}
             for v, (T, kp) in enumerate(zip(T_world_cam, keypoints))]
    # One view per line: readable, and json's C encoder (no indent) is about
    # 20 times faster than the indenting one on 50 views.
    head = json.dumps({"K": round_list(K), "image_size": list(image_size)})[:-1]
    body = ",\n  ".join(json.dumps(v) for v in views)
    files.atomic_write_bytes(Path(folder) / "cameras.json",
                          f'{head}, "views": [\n  {body}\n]}}\n'.encode())


def write_instance_meta(folder: str | os.PathLike, name: str, category: str, diagonal: float,
                        keypoint_names: list[str], keypoints_nocs: np.ndarray,
                        **extra: Any) -> None:
    """instance.json: the diagonal d and keypoints_nocs (K, 3); ``extra`` is stored as is."""
    files.write_json(Path(folder) / "instance.json",
                  {"name": name, "category": category, "diagonal": round(float(diagonal), 8),
                   "keypoint_names": list(keypoint_names), "keypoints_nocs": round_list(keypoints_nocs),
                   **extra})


def dataset_json(category: str, image_size: tuple[int, int], keypoint_names: list[str],
                 instances: list[str], splits: dict[str, list[str]],
                 depth_scale: float = 1e-4, **extra: Any) -> dict:
    """The content of ROOT/dataset.json for a dataset in the draco-synth/1 format."""
    return {"format": FORMAT, "category": category, "image_size": list(image_size),
            "depth_scale": depth_scale, "keypoint_names": list(keypoint_names),
            "instances": list(instances), "splits": splits, **extra}


def write_dataset_json(root: str | os.PathLike, *args, **kwargs) -> None:
    """Write ROOT/dataset.json; arguments as for dataset_json."""
    files.write_json(Path(root) / "dataset.json", dataset_json(*args, **kwargs))
