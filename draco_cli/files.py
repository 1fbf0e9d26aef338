"""Reading and writing the project's files: images, masks, depth, NOCS, JSON.

Conventions (docs/CONVENTIONS.md): NOCS PNGs hold R,G,B = x,y,z, 16-bit for data
(value / 65535) and 8-bit for viewing, background 0; depth PNGs are 16-bit
with ``value * depth_scale`` = depth in scene units and 0 = no depth; masks
are 8-bit 0/255. Every writer goes through a temporary file and a rename, so
an interrupted write never leaves a half-written file under the final name.
"""
from __future__ import annotations

import hashlib
import json
import os
import sys
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import cv2
import numpy as np

from .errors import DracoError


class DracoIOError(DracoError):
    """A file that cannot be read or does not hold what it should."""


# ---------------------------------------------------------------- native-library noise
VERBOSE_ENV = "DRACO_VERBOSE"


def set_verbose(on: bool) -> None:
    """Let native libraries (libpng, OpenCV, Open3D, ONNX Runtime) print to stderr
    (`draco --verbose`); inherited by worker processes through the environment."""
    os.environ[VERBOSE_ENV] = "1" if on else ""


def verbose() -> bool:
    return os.environ.get(VERBOSE_ENV, "") == "1"


_QUIET_LOCK = threading.Lock()
_QUIET = {"depth": 0, "saved": None}     # nested and multithreaded use share one redirect


@contextmanager
def native_quiet() -> Iterator[None]:
    """Send what C and C++ code writes to file descriptor 2 to /dev/null meanwhile
    (libpng's "libpng warning: iCCP: ...", OpenCV's and Open3D's warnings), unless
    verbose(): draco's own errors are one line, and the libraries' lines only
    repeat them or are harmless. Safe to nest and to use from several threads."""
    if verbose():
        yield
        return
    with _QUIET_LOCK:
        if _QUIET["depth"] == 0:
            try:
                try:
                    sys.stderr.flush()
                except (AttributeError, ValueError, OSError):
                    pass
                saved = os.dup(2)
                null = os.open(os.devnull, os.O_WRONLY)
                try:
                    os.dup2(null, 2)
                finally:
                    os.close(null)
                _QUIET["saved"] = saved
            except OSError:
                _QUIET["saved"] = None
        _QUIET["depth"] += 1
    try:
        yield
    finally:
        with _QUIET_LOCK:
            _QUIET["depth"] -= 1
            if _QUIET["depth"] == 0 and _QUIET["saved"] is not None:
                os.dup2(_QUIET["saved"], 2)
                os.close(_QUIET["saved"])
                _QUIET["saved"] = None


def open3d():
    """The open3d module, its warnings ("[Open3D WARNING] ...", printed on stdout, where
    they would break --json output) off unless verbose()."""
    import open3d as o3d

    level = o3d.utility.VerbosityLevel
    o3d.utility.set_verbosity_level(level.Warning if verbose() else level.Error)
    return o3d


# ---------------------------------------------------------------- atomic writes
_UMASK = os.umask(0)
os.umask(_UMASK)
# Temporary files are named ".<name>.<random>.<pid>.draco-tmp" beside their target, so
# that the leftovers of a killed run (kill -9) can be told from user files and removed
# by the next run (remove_stale_temps) once their process is gone.
TMP_SUFFIX = ".draco-tmp"


def _write_chunks(f, chunks) -> None:
    """Write byte chunks to an open file (one place for tests to simulate a full disk)."""
    for chunk in chunks:
        f.write(chunk)


def _as_write_error(e: OSError, path: Path) -> OSError:
    """The OSError ``e`` re-raised under the final name (not the hidden temporary one)."""
    err = OSError(e.errno, e.strerror or str(e), str(path))
    return err


def _stage(path: Path, chunks) -> Path:
    """Write ``chunks`` to a new temporary file beside ``path``; returns its name."""
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.",
                                   suffix=f".{os.getpid()}{TMP_SUFFIX}")
    except OSError as e:
        raise _as_write_error(e, path) from None
    try:
        with os.fdopen(fd, "wb") as f:
            _write_chunks(f, chunks)
        os.chmod(tmp, 0o666 & ~_UMASK)     # mkstemp makes 0600; outputs are for sharing
    except BaseException as e:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(e, OSError):
            raise _as_write_error(e, path) from None
        raise
    return Path(tmp)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder.

    On any failure (full disk included) the old file at ``path`` is left as it
    was and the temporary file is removed; the OSError names ``path``.
    """
    with atomic_path(path, data):
        pass


@contextmanager
def atomic_path(path: str | os.PathLike, data: bytes = b"") -> Iterator[Path]:
    """A temporary name beside ``path`` for a writer that takes a file name (ONNX, INT8).

    The temporary starts with ``data``; it is renamed to ``path`` when the block ends
    and removed when it raises, so an interrupted writer never leaves a half-written
    file under the final name; a killed run's temporary is found by remove_stale_temps.
    """
    path = Path(path)
    tmp = _stage(path, [data])
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException as e:
        tmp.unlink(missing_ok=True)
        if isinstance(e, OSError):
            raise _as_write_error(e, path) from None
        raise


def remove_stale_temps(folder: str | os.PathLike) -> None:
    """Remove our temporary files in ``folder`` left by runs whose process is gone."""
    try:
        entries = list(Path(folder).glob(f".*{TMP_SUFFIX}"))
    except OSError:
        return
    for p in entries:
        try:
            pid = int(p.name[:-len(TMP_SUFFIX)].rsplit(".", 1)[1])
        except (IndexError, ValueError):
            continue
        if pid == os.getpid() or _alive(pid):
            continue
        try:
            p.unlink()
        except OSError:
            pass


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True     # someone else's process
    return True


class Outputs:
    """The outputs of one run, made visible together.

    ``write_bytes`` / ``write_png`` / ``write_json`` stage each file as a
    temporary file beside its target; ``commit()`` renames them all into
    place. Used as a context manager, an exception (a full disk, Ctrl-C, an
    error later in the run) removes every staged file, so a failed run leaves
    no new output and the old files as they were.
    """

    def __init__(self) -> None:
        self._staged: list[tuple[Path, Path]] = []
        self._folders: set[Path] = set()

    def write_bytes(self, path: str | os.PathLike, data: bytes) -> None:
        path = Path(path)
        folder = path.parent
        if folder not in self._folders:
            self._folders.add(folder)
            remove_stale_temps(folder)
        self._staged.append((_stage(path, [data]), path))

    def write_png(self, path: str | os.PathLike, img: np.ndarray) -> None:
        self.write_bytes(path, encode_png(img))

    def write_json(self, path: str | os.PathLike, obj: Any) -> None:
        self.write_bytes(path, dumps_json(obj).encode())

    @property
    def paths(self) -> list[Path]:
        return [final for _, final in self._staged]

    def commit(self) -> None:
        """Rename every staged file into place (temporary files left are removed)."""
        try:
            while self._staged:
                tmp, final = self._staged[0]
                try:
                    os.replace(tmp, final)
                except OSError as e:
                    raise _as_write_error(e, final) from None
                self._staged.pop(0)
        finally:
            self.discard()

    def discard(self) -> None:
        """Remove every staged file not yet renamed."""
        for tmp, _ in self._staged:
            tmp.unlink(missing_ok=True)
        self._staged.clear()

    def __enter__(self) -> "Outputs":
        return self

    def __exit__(self, *exc) -> bool:
        self.discard()
        return False


def sha256(path: str | os.PathLike) -> str:
    """Hex sha256 of a file (model cards record it)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def dumps_json(obj: Any, sort_keys: bool = True) -> str:
    """JSON text with stable key order and float formatting (byte-reproducible);
    sort_keys=False keeps the dict's own order (model cards read top-down)."""
    return json.dumps(obj, indent=1, sort_keys=sort_keys) + "\n"


def write_json(path: str | os.PathLike, obj: Any, sort_keys: bool = True) -> None:
    atomic_write_bytes(path, dumps_json(obj, sort_keys).encode())


def read_json(path: str | os.PathLike) -> Any:
    path = Path(path)
    if path.is_dir():
        raise DracoIOError(f"{path}: is a folder, not a JSON file")
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise DracoIOError(f"{path}: file not found") from None
    except OSError as e:
        raise DracoIOError(f"{path}: cannot read ({e.strerror or e})") from None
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
    with native_quiet():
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


MAX_PIXELS = 100_000_000   # images larger than this (width x height) are refused


def image_header_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) from the header of a PNG, JPEG, GIF, BMP, WebP or TIFF file, without
    decoding it; None for another format or a header that cannot be parsed."""
    import struct

    try:
        if data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR":
            return struct.unpack(">II", data[16:24])
        if data[:6] in (b"GIF87a", b"GIF89a"):
            return struct.unpack("<HH", data[6:10])
        if data[:2] == b"BM":
            w, h = struct.unpack("<ii", data[18:26])
            return abs(w), abs(h)
        if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
            kind = data[12:16]
            if kind == b"VP8X":
                return (int.from_bytes(data[24:27], "little") + 1,
                        int.from_bytes(data[27:30], "little") + 1)
            if kind == b"VP8L":
                b = int.from_bytes(data[21:25], "little")
                return (b & 0x3FFF) + 1, ((b >> 14) & 0x3FFF) + 1
            if kind == b"VP8 ":
                w, h = struct.unpack("<HH", data[26:30])
                return w & 0x3FFF, h & 0x3FFF
            return None
        if data[:2] == b"\xff\xd8":
            i = 2
            while i + 4 <= len(data):
                if data[i] != 0xFF:
                    return None
                marker = data[i + 1]
                if marker == 0xFF:
                    i += 1
                    continue
                if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
                    i += 2
                    continue
                length = struct.unpack(">H", data[i + 2:i + 4])[0]
                if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
                    h, w = struct.unpack(">HH", data[i + 5:i + 9])
                    return w, h
                i += 2 + length
            return None
        if data[:4] in (b"II*\x00", b"MM\x00*"):
            e = "<" if data[:2] == b"II" else ">"
            ifd = struct.unpack(e + "I", data[4:8])[0]
            n = struct.unpack(e + "H", data[ifd:ifd + 2])[0]
            size = {}
            for k in range(n):
                entry = data[ifd + 2 + 12 * k: ifd + 14 + 12 * k]
                tag, typ = struct.unpack(e + "HH", entry[:4])
                if tag in (256, 257):
                    fmt = e + ("H" if typ == 3 else "I")
                    size[tag] = struct.unpack(fmt, entry[8:8 + struct.calcsize(fmt)])[0]
            if 256 in size and 257 in size:
                return size[256], size[257]
    except (struct.error, IndexError):
        return None
    return None


def check_image_size(path: str | os.PathLike, data) -> None:
    """Refuse an image whose header claims more than MAX_PIXELS, before it is decoded."""
    size = image_header_size(bytes(data[:1 << 16]))
    if size is not None and size[0] * size[1] > MAX_PIXELS:
        raise DracoIOError(f"{path}: the image is {size[0]}x{size[1]} "
                           f"({size[0] * size[1] / 1e6:.0f} megapixels), more than the "
                           f"{MAX_PIXELS / 1e6:.0f} megapixels draco reads")


def read_file_bytes(path: str | os.PathLike) -> np.ndarray:
    """The bytes of an image file as uint8, with one-line errors for what is not a file."""
    path = Path(path)
    if path.is_dir():
        raise DracoIOError(f"{path}: is a folder, not an image file")
    if not path.is_file():
        raise DracoIOError(f"{path}: file not found")
    try:
        data = np.fromfile(str(path), dtype=np.uint8)
    except OSError as e:
        raise DracoIOError(f"{path}: cannot read ({e.strerror or e})") from None
    if data.size == 0:
        raise DracoIOError(f"{path}: file is empty")
    return data


def decode_image(path: str | os.PathLike, data: np.ndarray, flags: int) -> np.ndarray:
    """cv2.imdecode with the size guard first and one-line errors."""
    check_image_size(path, data)
    try:
        with native_quiet():     # libpng / libjpeg warnings and errors: ours is one line
            arr = cv2.imdecode(data, flags)
    except cv2.error:
        arr = None
    if arr is None:
        raise DracoIOError(f"{path}: not a readable image")
    return arr


def read_photo(path: str | os.PathLike) -> np.ndarray:
    """A photo as (H, W, 3) float32 RGB in [0, 1]: 8- or 16-bit, gray, RGBA, EXIF-rotated."""
    path = Path(path)
    data = read_file_bytes(path)
    # The header's size is checked first (MAX_PIXELS): imdecode would allocate it.
    img = decode_image(path, data, cv2.IMREAD_COLOR | cv2.IMREAD_ANYDEPTH)  # applies EXIF
    del data
    top = 65535.0 if img.dtype == np.uint16 else 255.0
    out = np.ascontiguousarray(img[..., ::-1], dtype=np.float32)
    del img
    out /= np.float32(top)          # in place: one float copy of a large photo, not two
    return out


def _imread(path: str | os.PathLike, flags: int) -> np.ndarray:
    # imdecode (not imread) so that non-ASCII paths work and errors are ours.
    return decode_image(path, read_file_bytes(path), flags)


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


def read_mask(path: str | os.PathLike, *, strict: bool = False) -> np.ndarray:
    """(H, W) bool; any channel count, foreground where the value is > half range.

    ``strict`` (a dataset's masks, docs/DATASET.md): the file must be 8-bit and
    hold only 0 (background) and 255 (object); a mask of other grey levels (127,
    a soft matte) would otherwise read as an empty or partial mask.
    """
    arr = _imread(path, cv2.IMREAD_UNCHANGED)
    if arr.ndim == 3:
        arr = arr[..., 0]
    if strict:
        if arr.dtype != np.uint8:
            raise DracoIOError(f"{path}: a mask must be 8-bit (0 background, 255 object), "
                               f"got {arr.dtype}")
        levels = np.unique(arr)
        odd = levels[(levels != 0) & (levels != 255)]
        if odd.size:
            raise DracoIOError(f"{path}: a mask holds only 0 (background) and 255 (object), "
                               f"this one also {', '.join(map(str, odd[:3].tolist()))}"
                               + (" ..." if odd.size > 3 else ""))
        return arr == 255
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
    # In place: a photo-sized map (8000x6000) makes no extra float copies.
    q = np.where(valid[..., None], nocs, 0.0)
    np.clip(q, 0.0, 1.0, out=q)
    q *= top
    q += 0.5
    return q.astype(np.uint16 if bits == 16 else np.uint8)


def decode_nocs(values: np.ndarray) -> np.ndarray:
    """uint8 / uint16 (H, W, 3) -> float32 NOCS in [0, 1] (scale from the dtype)."""
    top = 65535.0 if values.dtype == np.uint16 else 255.0
    return values.astype(np.float32) / np.float32(top)


def read_nocs(path: str | os.PathLike, *, bits: int | None = None) -> np.ndarray:
    """(H, W, 3) float32 NOCS from an 8- or 16-bit PNG (bit depth read from the file).

    The file must have three channels (x, y, z as R, G, B; a fourth, alpha, is
    dropped): a grey image is not a NOCS map. ``bits`` (8 or 16) requires that
    bit depth (a dataset's NOCS maps are 16-bit).
    """
    arr = _imread(path, cv2.IMREAD_UNCHANGED)
    channels = 1 if arr.ndim == 2 else arr.shape[2]
    if channels not in (3, 4):
        raise DracoIOError(f"{path}: a NOCS map has 3 channels (x, y, z as R, G, B), this "
                           f"image has {channels}")
    if arr.dtype not in (np.uint8, np.uint16):
        raise DracoIOError(f"{path}: a NOCS map is 8- or 16-bit, got {arr.dtype}")
    if bits is not None and arr.dtype != (np.uint16 if bits == 16 else np.uint8):
        raise DracoIOError(f"{path}: NOCS map is {arr.dtype.itemsize * 8}-bit, the dataset "
                           f"format's are {bits}-bit")
    return decode_nocs(np.ascontiguousarray(arr[..., 2::-1]))     # BGR(A) -> RGB
