"""Reading and writing the project's files: images, masks, depth, NOCS, JSON.

Conventions (DESIGN.md): NOCS PNGs hold R,G,B = x,y,z, 16-bit for data
(value / 65535) and 8-bit for viewing, background 0; depth PNGs are 16-bit
with ``value * depth_scale`` = depth in scene units and 0 = no depth; masks
are 8-bit 0/255. Every writer goes through a temporary file and a rename, so
an interrupted write never leaves a half-written file under the final name.
"""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import cv2
import numpy as np


class DracoIOError(ValueError):
    """A file that cannot be read or does not hold what it should."""


# ---------------------------------------------------------------- atomic writes
_UMASK = os.umask(0)
os.umask(_UMASK)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o666 & ~_UMASK)     # mkstemp makes 0600; outputs are for sharing
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def dumps_json(obj: Any) -> str:
    """JSON text with stable key order and float formatting (byte-reproducible)."""
    return json.dumps(obj, indent=1, sort_keys=True) + "\n"


def write_json(path: str | os.PathLike, obj: Any) -> None:
    atomic_write_bytes(path, dumps_json(obj).encode())


def read_json(path: str | os.PathLike) -> Any:
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise DracoIOError(f"{path}: file not found") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise DracoIOError(f"{path}: not valid JSON ({e})") from None


# ---------------------------------------------------------------- images
def encode_png(img: np.ndarray, compression: int = 3, fast: bool = False) -> bytes:
    """PNG bytes of an (H, W), (H, W, 3) RGB or (H, W, 4) RGBA uint8/uint16 array.

    ``fast`` uses the "up" filter alone (no per-row filter search) and zlib's
    run-length strategy at level 1: on rendered 128x128 views (RGB, mask,
    depth, NOCS) 2.2 ms instead of 4.5 ms for the four, 8 % larger files.
    """
    if img.dtype not in (np.uint8, np.uint16):
        raise TypeError(f"PNG needs uint8 or uint16, got {img.dtype}")
    if img.ndim == 3 and img.shape[2] == 3:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    elif img.ndim == 3 and img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_RGBA2BGRA)
    params = [cv2.IMWRITE_PNG_COMPRESSION, 1 if fast else compression]
    if fast:
        params += [cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_RLE]
        if hasattr(cv2, "IMWRITE_PNG_FILTER"):  # OpenCV >= 4.10
            params += [cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_UP]
    ok, buf = cv2.imencode(".png", img, params)
    if not ok:
        raise DracoIOError("PNG encoding failed")
    return buf.tobytes()


def write_png(path: str | os.PathLike, img: np.ndarray) -> None:
    """Atomically write an RGB / grayscale uint8 or uint16 array as PNG."""
    atomic_write_bytes(path, encode_png(img))


def read_image(path: str | os.PathLike, *, keep_depth: bool = False) -> np.ndarray:
    """Read an image file as RGB.

    Returns (H, W, 3) uint8, or uint16 when ``keep_depth`` and the file is
    16-bit. Grayscale is expanded to RGB and alpha dropped.
    """
    arr = _imread(path, cv2.IMREAD_UNCHANGED if keep_depth else cv2.IMREAD_COLOR)
    if arr.ndim == 2:
        arr = np.repeat(arr[..., None], 3, axis=2)
    elif arr.shape[2] == 4:
        arr = arr[..., :3]
    arr = np.ascontiguousarray(arr[..., ::-1])  # BGR -> RGB
    if keep_depth and arr.dtype not in (np.uint8, np.uint16):
        raise DracoIOError(f"{path}: unsupported pixel type {arr.dtype}")
    return arr


def _imread(path: str | os.PathLike, flags: int) -> np.ndarray:
    path = Path(path)
    if not path.is_file():
        raise DracoIOError(f"{path}: file not found")
    # imdecode (not imread) so that non-ASCII paths work and errors are ours.
    data = np.fromfile(str(path), dtype=np.uint8)
    if data.size == 0:
        raise DracoIOError(f"{path}: file is empty")
    arr = cv2.imdecode(data, flags)
    if arr is None:
        raise DracoIOError(f"{path}: not a readable image")
    return arr


def read_gray(path: str | os.PathLike) -> np.ndarray:
    """(H, W) uint8 or uint16 single-channel image, as stored."""
    arr = _imread(path, cv2.IMREAD_UNCHANGED)
    if arr.ndim == 3:
        raise DracoIOError(f"{path}: expected a single-channel image, got {arr.shape[2]} channels")
    return arr


# ---------------------------------------------------------------- masks
def encode_mask(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool -> (H, W) uint8 in {0, 255}."""
    return np.where(mask, 255, 0).astype(np.uint8)


def read_mask(path: str | os.PathLike) -> np.ndarray:
    """(H, W) bool; any channel count, foreground where the value is > half range."""
    arr = _imread(path, cv2.IMREAD_UNCHANGED)
    if arr.ndim == 3:
        arr = arr[..., 0]
    half = 32767 if arr.dtype == np.uint16 else 127
    return arr > half


# ---------------------------------------------------------------- depth
def encode_depth(depth: np.ndarray, depth_scale: float) -> np.ndarray:
    """(H, W) float depth (0 or non-finite = none) -> (H, W) uint16 PNG values.

    Raises ValueError when a depth does not fit into 16 bits at this scale.
    """
    d = np.where(np.isfinite(depth) & (depth > 0), depth, 0.0)
    q = np.rint(d / depth_scale)
    if q.max(initial=0) > 65535:
        raise ValueError(f"depth {d.max():.4g} exceeds the 16-bit range at depth_scale {depth_scale}")
    return q.astype(np.uint16)


def decode_depth(values: np.ndarray, depth_scale: float) -> np.ndarray:
    """(H, W) uint16 -> (H, W) float32 depth; 0 stays 0 (no depth)."""
    return values.astype(np.float32) * np.float32(depth_scale)


def read_depth(path: str | os.PathLike, depth_scale: float | None = None) -> np.ndarray:
    """(H, W) float32 depth from a 16-bit PNG (needs depth_scale) or a .npy file."""
    path = Path(path)
    if path.suffix.lower() == ".npy":
        try:
            arr = np.load(path)
        except (OSError, ValueError) as e:
            raise DracoIOError(f"{path}: not a readable .npy file ({e})") from None
        if arr.ndim != 2:
            raise DracoIOError(f"{path}: depth must be (H, W), got shape {arr.shape}")
        return arr.astype(np.float32)
    arr = read_gray(path)
    if arr.dtype != np.uint16:
        raise DracoIOError(f"{path}: depth PNG must be 16-bit, got {arr.dtype}")
    if depth_scale is None or not depth_scale > 0:
        raise DracoIOError(f"{path}: a positive depth_scale is needed to read a depth PNG")
    return decode_depth(arr, depth_scale)


# ---------------------------------------------------------------- NOCS
def encode_nocs(nocs: np.ndarray, mask: np.ndarray | None = None, bits: int = 16) -> np.ndarray:
    """(H, W, 3) float NOCS in [0, 1] -> uint16 (bits=16) or uint8 (bits=8) RGB.

    Pixels outside ``mask`` (or non-finite) are written as 0.
    """
    if bits not in (8, 16):
        raise ValueError("bits must be 8 or 16")
    top = 65535 if bits == 16 else 255
    # Channel-wise tests: a reduction over the short last axis is slow in NumPy.
    valid = np.isfinite(nocs[..., 0]) & np.isfinite(nocs[..., 1]) & np.isfinite(nocs[..., 2])
    if mask is not None:
        valid &= mask
    q = np.clip(np.where(valid[..., None], nocs, 0.0), 0.0, 1.0) * top + 0.5
    return q.astype(np.uint16 if bits == 16 else np.uint8)


def decode_nocs(values: np.ndarray) -> np.ndarray:
    """uint8 / uint16 (H, W, 3) -> float32 NOCS in [0, 1] (scale from the dtype)."""
    top = 65535.0 if values.dtype == np.uint16 else 255.0
    return values.astype(np.float32) / np.float32(top)


def read_nocs(path: str | os.PathLike) -> np.ndarray:
    """(H, W, 3) float32 NOCS from an 8- or 16-bit PNG (bit depth read from the file)."""
    arr = read_image(path, keep_depth=True)
    return decode_nocs(arr)
