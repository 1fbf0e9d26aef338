"""Pictures for people: colour maps, keypoint overlays, dataset montages."""
from __future__ import annotations

import cv2
import numpy as np

from . import files


def colorize_depth(depth: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """(H, W) depth -> (H, W, 3) uint8 RGB (turbo, near = warm), black where no depth."""
    valid = depth > 0 if mask is None else mask & (depth > 0)
    out = np.zeros(depth.shape + (3,), np.uint8)
    if valid.any():
        lo, hi = np.percentile(depth[valid], [1, 99])
        t = np.clip((depth - lo) / max(hi - lo, 1e-9), 0, 1)
        cm = cv2.applyColorMap(((1 - t) * 255).astype(np.uint8), cv2.COLORMAP_TURBO)[..., ::-1]
        out[valid] = cm[valid]
    return out


def nocs_to_rgb8(nocs: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """(H, W, 3) NOCS in [0, 1] -> viewable 8-bit RGB, black background."""
    return files.encode_nocs(nocs, mask, bits=8)


def draw_keypoints(rgb: np.ndarray, keypoints: np.ndarray, radius: int = 2) -> np.ndarray:
    """Copy of rgb (H, W, 3) with visible keypoints (K, 3: u, v, vis) drawn, hue by index."""
    out = rgb.copy()
    k = len(keypoints)
    for i, (u, v, vis) in enumerate(keypoints):
        if not vis:
            continue
        hue = int(180 * i / max(k, 1))
        color = cv2.cvtColor(np.uint8([[[hue, 255, 255]]]), cv2.COLOR_HSV2RGB)[0, 0]
        cv2.circle(out, (int(round(u)), int(round(v))), radius, tuple(int(c) for c in color), -1,
                   lineType=cv2.LINE_AA)
    return out


def label(img: np.ndarray, text: str) -> np.ndarray:
    """Copy of img with a small caption in the top-left corner."""
    out = img.copy()
    cv2.putText(out, text, (3, 11), cv2.FONT_HERSHEY_SIMPLEX, 0.33, (0, 0, 0), 2, cv2.LINE_AA)
    cv2.putText(out, text, (3, 11), cv2.FONT_HERSHEY_SIMPLEX, 0.33, (255, 255, 255), 1,
                cv2.LINE_AA)
    return out


def dataset_montage(info, n_instances: int = 4, n_views: int = 3) -> np.ndarray:
    """Grid image: one row per (instance, view) with RGB, keypoints, mask, depth, NOCS."""
    from .dataset import load_instance

    rows = []
    names = info.instances[:n_instances]
    for name in names:
        data = load_instance(info, name)
        picks = np.linspace(0, len(data.rgb) - 1, n_views).round().astype(int)
        for v in picks:
            mask = data.mask[v]
            tiles = [label(data.rgb[v], f"{name} #{v}"),
                     label(draw_keypoints(data.rgb[v], data.keypoints[v]), "keypoints"),
                     label(np.repeat(files.encode_mask(mask)[..., None], 3, 2), "mask")]
            if data.depth is not None:
                tiles += [label(colorize_depth(data.depth[v], mask), "depth"),
                          label(nocs_to_rgb8(data.nocs[v], mask), "NOCS")]
            rows.append(np.concatenate(tiles, axis=1))
    return np.concatenate(rows, axis=0)


def draw_pose(rgb: np.ndarray, K: np.ndarray, pose) -> np.ndarray:
    """Copy of rgb with the pose's 3D box (edges) and object axes (x red, y green,
    z blue) projected with K (3, 3)."""
    out = rgb.copy()
    corners = pose.corners
    if (corners[:, 2] <= 0).any():
        return out
    uv = corners[:, :2] / corners[:, 2:] * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
    pts = [tuple(int(round(v)) for v in p) for p in uv]
    thick = max(1, round(min(rgb.shape[:2]) / 200))
    for a in range(8):
        for bit in (1, 2, 4):
            b = a | bit
            if b != a:
                cv2.line(out, pts[a], pts[b], (255, 255, 0), thick, cv2.LINE_AA)
    origin = pose.t
    for axis, color in enumerate(((255, 0, 0), (0, 255, 0), (0, 0, 255))):
        tip = origin + pose.R[:, axis] * pose.size[axis] / 2
        seg = np.array([origin, tip])
        if (seg[:, 2] <= 0).any():
            continue
        p = seg[:, :2] / seg[:, 2:] * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
        cv2.arrowedLine(out, tuple(int(round(v)) for v in p[0]),
                        tuple(int(round(v)) for v in p[1]), color, thick, cv2.LINE_AA,
                        tipLength=0.15)
    return out


def line_plot(x: np.ndarray, series: dict[str, np.ndarray], title: str, xlabel: str,
              size: tuple[int, int] = (420, 300)) -> np.ndarray:
    """A small line chart (RGB uint8) of series {label: y (len(x),)} with y in [0, 100]."""
    w, h = size
    left, right, top, bottom = 44, 12, 26, 36
    img = np.full((h, w, 3), 255, np.uint8)
    pw, ph = w - left - right, h - top - bottom
    to_px = lambda xv, yv: (int(left + pw * (xv - x[0]) / max(x[-1] - x[0], 1e-9)),  # noqa: E731
                            int(top + ph * (1 - yv / 100)))
    for yv in range(0, 101, 20):                                   # grid and y ticks
        _, py = to_px(x[0], yv)
        cv2.line(img, (left, py), (left + pw, py), (225, 225, 225), 1)
        cv2.putText(img, str(yv), (8, py + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (60, 60, 60), 1,
                    cv2.LINE_AA)
    for xv in np.linspace(x[0], x[-1], 7):
        px, _ = to_px(xv, 0)
        cv2.putText(img, f"{xv:g}", (px - 8, top + ph + 14), cv2.FONT_HERSHEY_SIMPLEX, 0.35,
                    (60, 60, 60), 1, cv2.LINE_AA)
    cv2.rectangle(img, (left, top), (left + pw, top + ph), (120, 120, 120), 1)
    colours = [(31, 119, 180), (214, 39, 40), (44, 160, 44), (148, 103, 189)]
    for k, (name, y) in enumerate(series.items()):
        pts = np.array([to_px(a, b) for a, b in zip(x, np.nan_to_num(y))], np.int32)
        cv2.polylines(img, [pts], False, colours[k % 4], 2, cv2.LINE_AA)
        cv2.putText(img, name, (left + 8, top + 16 + 14 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                    colours[k % 4], 1, cv2.LINE_AA)
    cv2.putText(img, title, (left, 17), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, xlabel, (left + pw // 2 - 30, h - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                (0, 0, 0), 1, cv2.LINE_AA)
    return img
