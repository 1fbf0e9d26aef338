"""Camera intrinsics: the Intrinsics record, the named cameras and the file formats read.

Formats: JSON in several layouts (fx/fy/cx/cy, a 3x3 K, BOP scene_camera.json
entries), OpenCV YAML; presets by name (PRESETS). The pinhole maths on arrays
is in draco_cli.geometry.camera.
"""
from __future__ import annotations

import numpy as np

from .camera import intrinsics_from_fov
from ..conventions import PIXEL_CENTRE
from ..errors import DracoError


class IntrinsicsError(DracoError):
    """Intrinsics that cannot be read or make no sense; the message names file and field."""


# Named cameras: the NOCS datasets' published intrinsics (640x480) and ours.
PRESETS = {
    "nocs-camera": dict(fx=577.5, fy=577.5, cx=319.5, cy=239.5, width=640, height=480),
    "nocs-real": dict(fx=591.0125, fy=590.16775, cx=322.525, cy=244.11084, width=640,
                      height=480),
    "draco20k": dict(fx=888.88, fy=1000.0, cx=320.0, cy=240.0, width=640, height=480),
}


def _synth_preset(size: int) -> dict:
    K = intrinsics_from_fov(size, size, 48.0)
    return dict(fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2], width=size, height=size)


for _s in (64, 128, 256):
    PRESETS[f"draco-synth-{_s}"] = _synth_preset(_s)


class Intrinsics:
    """Pinhole intrinsics fx, fy, cx, cy (pixels, OpenCV convention) and image size."""

    def __init__(self, fx: float, fy: float, cx: float, cy: float,
                 width: int | None = None, height: int | None = None, source: str = "?"):
        self.fx, self.fy, self.cx, self.cy = float(fx), float(fy), float(cx), float(cy)
        self.width = None if width is None else int(width)
        self.height = None if height is None else int(height)
        self.source = source
        self.validate()

    def validate(self) -> None:
        vals = dict(fx=self.fx, fy=self.fy, cx=self.cx, cy=self.cy)
        for k, v in vals.items():
            if not np.isfinite(v):
                raise IntrinsicsError(f"{self.source}: {k}: not a finite number")
        if self.fx <= 0 or self.fy <= 0:
            raise IntrinsicsError(f"{self.source}: fx, fy: focal lengths must be positive")
        if self.width is not None and self.height is not None:
            if self.width <= 0 or self.height <= 0:
                raise IntrinsicsError(f"{self.source}: width, height: must be positive")
            if not (-0.5 <= self.cx <= self.width - 0.5 and -0.5 <= self.cy <= self.height - 0.5):
                raise IntrinsicsError(f"{self.source}: cx, cy: principal point "
                                      f"({self.cx:g}, {self.cy:g}) lies outside the "
                                      f"{self.width}x{self.height} image")

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])

    def resized(self, width: int, height: int) -> "Intrinsics":
        """Intrinsics of the image resized to width x height (needs the original size)."""
        if self.width is None or self.height is None:
            raise IntrinsicsError(f"{self.source}: the image size is needed to rescale K")
        sx, sy = width / self.width, height / self.height
        # Pixel centres at integers: u' + 0.5 = (u + 0.5) * sx.
        c = PIXEL_CENTRE
        return Intrinsics(self.fx * sx, self.fy * sy, (self.cx + c) * sx - c,
                          (self.cy + c) * sy - c, width, height, self.source)

    def cropped(self, x: int, y: int, width: int, height: int) -> "Intrinsics":
        """Intrinsics of the crop whose top-left pixel is (x, y)."""
        return Intrinsics(self.fx, self.fy, self.cx - x, self.cy - y, width, height, self.source)

    def for_image(self, width: int, height: int) -> "Intrinsics":
        """These intrinsics for an image of the given size: rescaled if the file's size
        differs (same aspect ratio), as they are otherwise."""
        if self.width is None or (self.width, self.height) == (width, height):
            out = Intrinsics(self.fx, self.fy, self.cx, self.cy, width, height, self.source)
            return out
        if abs(width / height - self.width / self.height) > 1e-3:
            raise IntrinsicsError(f"{self.source}: intrinsics are for {self.width}x{self.height}"
                                  f", the image is {width}x{height} (another aspect ratio)")
        return self.resized(width, height)


def _num(obj: dict, key: str, where: str) -> float:
    if key not in obj:
        raise IntrinsicsError(f"{where}: {key}: missing")
    try:
        return float(obj[key])
    except (TypeError, ValueError):
        raise IntrinsicsError(f"{where}: {key}: not a number") from None


def _matrix3(values, where: str, key: str, column_major: bool = False) -> np.ndarray:
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise IntrinsicsError(f"{where}: {key}: expected 9 numbers or a 3x3 matrix") from None
    if arr.size != 9:
        raise IntrinsicsError(f"{where}: {key}: expected 9 numbers or a 3x3 matrix, "
                              f"got {arr.size}")
    K = arr.reshape(3, 3)
    K = K.T if column_major else K
    if not np.isfinite(K).all():
        raise IntrinsicsError(f"{where}: {key}: holds non-finite numbers")
    if abs(K[0, 1]) > 1e-9 or abs(K[1, 0]) > 1e-9 or not np.allclose(K[2], [0, 0, 1]):
        raise IntrinsicsError(f"{where}: {key}: not a pinhole matrix [[fx,0,cx],[0,fy,cy],"
                              f"[0,0,1]]" + (" (stored column-major?)" if not column_major
                                             and np.allclose(K[:, 2], [0, 0, 1]) else ""))
    return K


def _from_K(K: np.ndarray, width, height, where: str) -> Intrinsics:
    return Intrinsics(K[0, 0], K[1, 1], K[0, 2], K[1, 2], width, height, where)


def parse_intrinsics(obj, where: str = "intrinsics", image_id: int | None = None
                     ) -> Intrinsics:
    """Intrinsics from a parsed JSON object in any supported layout.

    {"fx","fy","cx","cy"} (+ "width","height"; BOP camera.json); {"K": 3x3 or 9}
    (+ size); Open3D PinholeCameraIntrinsic ({"intrinsic_matrix": 9 numbers,
    COLUMN-major, "width", "height"}); BOP scene_camera.json ({"<im_id>":
    {"cam_K": 9 numbers row-major}}; ``image_id`` picks the entry, else the
    first).
    """
    if not isinstance(obj, dict):
        raise IntrinsicsError(f"{where}: expected a JSON object")
    w, h = obj.get("width", obj.get("image_width")), obj.get("height", obj.get("image_height"))
    size = obj.get("image_size")  # draco-synth cameras.json / dataset.json: [W, H]
    if w is None and isinstance(size, list) and len(size) == 2:
        w, h = size
    if "intrinsic_matrix" in obj:  # Open3D: column-major
        K = _matrix3(obj["intrinsic_matrix"], where, "intrinsic_matrix", column_major=True)
        return _from_K(K, w, h, where)
    if "K" in obj:
        return _from_K(_matrix3(obj["K"], where, "K"), w, h, where)
    if "fx" in obj:
        return Intrinsics(_num(obj, "fx", where), _num(obj, "fy", where), _num(obj, "cx", where),
                          _num(obj, "cy", where), w, h, where)
    entries = {k: v for k, v in obj.items() if isinstance(v, dict) and "cam_K" in v}
    if entries:  # BOP scene_camera.json
        key = str(image_id) if image_id is not None else sorted(entries, key=_int_key)[0]
        if key not in entries:
            raise IntrinsicsError(f"{where}: no entry for image id {image_id} "
                                  f"(has {len(entries)} entries)")
        K = _matrix3(entries[key]["cam_K"], where, f"{key}.cam_K")
        return _from_K(K, w, h, where)
    raise IntrinsicsError(f"{where}: no intrinsics found (expected fx/fy/cx/cy, K, "
                          f"intrinsic_matrix or BOP cam_K entries)")


def _int_key(k: str):
    return (0, int(k)) if k.lstrip("-").isdigit() else (1, k)


def _parse_yaml(text: str, where: str) -> Intrinsics:
    """ROS camera_info / OpenCV calibration YAML: camera_matrix {rows, cols, data}."""
    import re

    def scalar(name):
        m = re.search(rf"^\s*{name}\s*:\s*([-+0-9.eE]+)", text, re.M)
        return int(float(m.group(1))) if m else None

    m = re.search(r"camera_matrix\s*:(.*?)(?:\n\S|\Z)", text, re.S)
    if not m:
        raise IntrinsicsError(f"{where}: camera_matrix: missing")
    block = m.group(1)
    d = re.search(r"data\s*:\s*\[([^\]]*)\]", block, re.S)
    if not d:
        raise IntrinsicsError(f"{where}: camera_matrix.data: missing")
    try:
        values = [float(v) for v in d.group(1).replace("\n", " ").split(",") if v.strip()]
    except ValueError:
        raise IntrinsicsError(f"{where}: camera_matrix.data: not numbers") from None
    K = _matrix3(values, where, "camera_matrix.data")
    return _from_K(K, scalar("image_width"), scalar("image_height"), where)


def load_intrinsics(spec: str, image_id: int | None = None) -> Intrinsics:
    """Intrinsics from a file (.json, .yaml / .yml) or a preset name (PRESETS)."""
    import json
    from pathlib import Path

    if spec in PRESETS:
        return Intrinsics(**PRESETS[spec], source=spec)
    path = Path(spec)
    if path.is_dir():
        raise IntrinsicsError(f"{spec}: is a folder, not an intrinsics file")
    if not path.is_file():
        raise IntrinsicsError(f"{spec}: no such file, and not a preset "
                              f"({', '.join(sorted(PRESETS))})")
    text = path.read_text(errors="replace")
    if path.suffix.lower() in (".yaml", ".yml"):
        return _parse_yaml(text, str(path))
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as e:
        raise IntrinsicsError(f"{path}: not valid JSON ({e})") from None
    return parse_intrinsics(obj, str(path), image_id)
