"""Multiview fusion: the set union of the NOCS points of several views.

In the canonical frame the views need no registration: every view's NOCS
points already live in the same unit cube, which is what canonicalization
buys. The union is optionally cleaned (points seen by too few views,
voxel down-sampling, statistical outliers) and written as a binary PLY.
"""
from __future__ import annotations

import glob
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import files
from .conventions import valid_nocs


PHOTO_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")
_MAPS = (".nocs.png", ".mask.png", ".depth.png")   # draco outputs that are not photos


@dataclass
class ViewFiles:
    """One view: a NOCS map (with optional sibling mask / rgb) or, with nocs None, a photo
    whose maps the model predicts."""

    nocs: Path | None
    mask: Path | None
    rgb: Path | None

    @property
    def path(self) -> Path:
        return self.nocs or self.rgb


def _sibling(nocs: Path, kind: str) -> Path | None:
    name = nocs.name
    stem = name[: -len(".nocs.png")] if name.endswith(".nocs.png") else nocs.stem
    cand = nocs.with_name(f"{stem}.{kind}.png")
    return cand if cand.is_file() else None


def _view(path: Path) -> ViewFiles:
    if path.name.endswith(".nocs.png"):
        return ViewFiles(path, _sibling(path, "mask"), _sibling(path, "rgb"))
    return ViewFiles(None, None, path)


def collect_views(specs: list[str]) -> list[ViewFiles]:
    """Views named by files, folders or glob patterns, in order.

    *.nocs.png files are NOCS maps; other images are photos. A folder gives its
    *.nocs.png maps, or its photos when it has no maps.
    """
    paths: list[Path] = []
    for spec in specs:
        p = Path(spec)
        if p.is_dir():
            maps = sorted(p.glob("*.nocs.png"))
            paths += maps or sorted(q for q in p.iterdir()
                                    if q.suffix.lower() in PHOTO_SUFFIXES
                                    and not q.name.endswith(_MAPS))
        elif any(ch in spec for ch in "*?["):
            paths += [Path(x) for x in sorted(glob.glob(spec))]
        else:
            paths.append(p)
    return [_view(p) for p in paths]


def masked_points(nocs: np.ndarray, mask: np.ndarray,
                  rgb: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """NOCS points (N, 3) of the object pixels and their colours (N, 3) in 0..1.

    nocs (H, W, 3) in [0, 1] (0 = background); mask (H, W) bool; rgb (H, W, 3)
    in 0..1 or None (colour = NOCS).
    """
    mask = mask & np.isfinite(nocs).all(-1) & valid_nocs(nocs)
    pts = nocs[mask].astype(np.float32)
    return pts, (rgb[mask].astype(np.float32) if rgb is not None else pts.copy())


def view_points(view: ViewFiles, color: str = "rgb") -> tuple[np.ndarray, np.ndarray]:
    """NOCS points (N, 3) in [0, 1] of a view's object pixels and their colours (N, 3) 0..1.

    The mask is the sibling *.mask.png, else NOCS > 0; colours come from the
    sibling *.rgb.png (or the NOCS itself with color="nocs" or without one).
    """
    nocs = files.read_nocs(view.nocs)
    mask = files.read_mask(view.mask) if view.mask is not None else valid_nocs(nocs)
    if mask.shape != nocs.shape[:2]:
        raise files.DracoIOError(f"{view.mask}: size {mask.shape[1]}x{mask.shape[0]} differs from "
                              f"{view.nocs} ({nocs.shape[1]}x{nocs.shape[0]})")
    rgb = None
    if color == "rgb" and view.rgb is not None:
        rgb = files.read_image(view.rgb)
        if rgb.shape[:2] != nocs.shape[:2]:
            raise files.DracoIOError(f"{view.rgb}: size differs from {view.nocs}")
        rgb = rgb.astype(np.float32) / 255.0
    pts, cols = masked_points(nocs, mask, rgb)
    if not len(pts):
        raise files.DracoIOError(f"{view.nocs}: no object pixels (empty mask)")
    return pts, cols


# Statistical outlier removal (clean=True): a point goes when its mean distance to its
# CLEAN_NEIGHBOURS nearest neighbours exceeds the mean of all by CLEAN_STD standard
# deviations. It runs on the cloud's occupied cells of a grid (CLEAN_CELL of the cube,
# coarsened while more than CLEAN_MAX_CELLS are occupied), not on the points: a large
# photo's map repeats each of the network's values over many pixels, and a point among
# its own copies has neighbours at distance 0 (Open3D then drops it: a 2048-pixel photo
# kept 17 of 570,435 points), while a dense cloud would only cost time.
CLEAN_NEIGHBOURS = 20
CLEAN_STD = 2.0
CLEAN_CELL = 1.0 / 4096
CLEAN_MAX_CELLS = 400_000


def _cells(P: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Cell ids of points (N, 3) on a grid of ``cell``: (unique ids, inverse (N,))."""
    keys = np.floor(P / cell).astype(np.int64)
    keys -= keys.min(0)
    span = keys.max(0) + 1
    flat = (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]
    return np.unique(flat, return_inverse=True)


def clean_mask(P: np.ndarray, neighbours: int = CLEAN_NEIGHBOURS, std_ratio: float = CLEAN_STD,
               cell: float = CLEAN_CELL, max_cells: int = CLEAN_MAX_CELLS) -> np.ndarray:
    """Which points (N, 3) the statistical outlier removal keeps, (N,) bool.

    The test runs on the centroids of the occupied grid cells (see CLEAN_CELL), so
    that it does not depend on how many pixels repeat one point: a photo 16 times
    larger gives the same cloud, each point 256 times.
    """
    o3d = files.open3d()

    if len(P) == 0:
        return np.zeros(0, bool)
    while True:
        ids, inverse = _cells(P, cell)
        if len(ids) <= max_cells:
            break
        cell *= 2
    if len(ids) <= neighbours:
        return np.ones(len(P), bool)
    counts = np.bincount(inverse, minlength=len(ids)).astype(np.float64)
    centroids = np.stack([np.bincount(inverse, P[:, k], len(ids)) for k in range(3)], 1)
    centroids /= counts[:, None]
    with files.native_quiet():
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(centroids))
        _, kept = pcd.remove_statistical_outlier(nb_neighbors=neighbours, std_ratio=std_ratio)
    keep = np.zeros(len(ids), bool)
    keep[np.asarray(kept, np.int64)] = True
    return keep[inverse]


def fuse(points: list[np.ndarray], colors: list[np.ndarray], voxel: float | None = None,
         min_views: int = 1, clean: bool = True) -> tuple[np.ndarray, np.ndarray, dict]:
    """Union of per-view points (each (N_i, 3)) with colours; returns points, colours, stats.

    min_views keeps points whose voxel (size ``voxel``, or 1/128 of the cube)
    was seen by at least that many views; voxel down-samples; clean removes
    statistical outliers (20 neighbours, 2 standard deviations, on the occupied
    cells of a fine grid: clean_mask).
    """
    o3d = files.open3d()

    P = np.concatenate(points).astype(np.float64)
    C = np.concatenate(colors).astype(np.float64)
    stats = {"views": len(points), "points_in": int(len(P))}
    if min_views > 1:
        cell = voxel or 1.0 / 128
        keys = np.floor(P / cell).astype(np.int64)
        view_of = np.concatenate([np.full(len(p), i) for i, p in enumerate(points)])
        flat = (keys[:, 0] * 1_000_003 + keys[:, 1]) * 1_000_003 + keys[:, 2]
        pairs = np.unique(np.stack([flat, view_of], 1), axis=0)
        ids, counts = np.unique(pairs[:, 0], return_counts=True)
        seen = counts[np.searchsorted(ids, flat)]
        P, C = P[seen >= min_views], C[seen >= min_views]
    if voxel:
        with files.native_quiet():
            pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(P))
            pcd.colors = o3d.utility.Vector3dVector(np.clip(C, 0, 1))
            pcd = pcd.voxel_down_sample(voxel)
        P, C = np.asarray(pcd.points), np.asarray(pcd.colors)
    else:
        C = np.clip(C, 0, 1)
    if clean and len(P) > CLEAN_NEIGHBOURS:
        keep = clean_mask(P)
        P, C = P[keep], C[keep]
    stats["points_out"] = int(len(P))
    if len(P):
        stats["extent"] = (P.max(0) - P.min(0)).round(6).tolist()
    return P, C, stats


def _open3d_write(tmp: str, points: np.ndarray, colors: np.ndarray) -> bool:
    """Open3D's binary PLY writer (double x, y, z; uchar colours); its own success flag."""
    o3d = files.open3d()

    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, np.float64)))
    pcd.colors = o3d.utility.Vector3dVector(np.clip(np.asarray(colors, np.float64), 0, 1))
    with files.native_quiet():     # "[Open3D WARNING] Write PLY failed": ours is one line
        return bool(o3d.io.write_point_cloud(tmp, pcd, write_ascii=False, print_progress=False))


def _ply_complete(path: str, n_points: int) -> bool:
    """Whether the binary PLY at ``path`` holds its header and all n_points vertices.

    Open3D reports success even when the disk fills up halfway; the vertex
    layout (3 doubles + 3 bytes) fixes the size a whole file must have.
    """
    with open(path, "rb") as f:
        head = f.read(4096)
        end = head.find(b"end_header\n")
        if end < 0 or b"format binary_little_endian" not in head[:end]:
            return False
        f.seek(0, os.SEEK_END)
        return f.tell() == end + len(b"end_header\n") + 27 * n_points


def write_ply(path: str | os.PathLike, points: np.ndarray, colors: np.ndarray) -> None:
    """Binary PLY with colours (Open3D's writer), through a temporary file renamed into place.

    The written file is checked against the point count (Open3D's writer does
    not report a full disk): on a failure the OSError names ``path``, the
    temporary file is removed and an old file at ``path`` is kept as it was.
    """
    import errno
    import tempfile

    path = Path(path)
    points = np.asarray(points, np.float64).reshape(-1, 3)
    if len(points) != len(np.asarray(colors).reshape(-1, 3)):
        raise ValueError(f"{len(points)} points but {len(colors)} colours")
    files.remove_stale_temps(path.parent)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.",
                                   suffix=f".{os.getpid()}.ply{files.TMP_SUFFIX}")
    except OSError as e:
        raise files._as_write_error(e, path) from None
    os.close(fd)
    ply = tmp[:-len(files.TMP_SUFFIX)]   # Open3D picks the format from the .ply suffix
    try:
        os.replace(tmp, ply)
        if not (_open3d_write(ply, points, colors) and _ply_complete(ply, len(points))):
            raise OSError(errno.ENOSPC, "the PLY was not written completely "
                          "(No space left on device?)", str(path))
        os.chmod(ply, 0o666 & ~files._UMASK)   # mkstemp makes 0600; outputs are for sharing
        os.replace(ply, path)
    except BaseException as e:
        for leftover in (tmp, ply):
            Path(leftover).unlink(missing_ok=True)
        if isinstance(e, OSError) and e.filename != str(path):
            raise files._as_write_error(e, path) from None
        raise
