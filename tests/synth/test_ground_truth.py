"""The rendered ground truth is self-consistent: depth, poses, NOCS, keypoints, RGB."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from draco_cli.geometry.camera import backproject, project, transform
from draco_cli.dataset import load_dataset, load_instance

CATEGORIES = ("car", "airplane")


def _instances(root):
    info = load_dataset(root)
    return [load_instance(info, n) for n in info.instances]


@pytest.mark.parametrize("category", CATEGORIES)
def test_depth_pose_and_nocs_agree(rendered, category):
    # X_world = T_world_cam * backproject(depth) must equal (NOCS - 0.5) * d.
    for data in _instances(rendered[category]):
        for v in range(len(data.rgb)):
            m = data.mask[v]
            assert m.sum() > 50, "object should be visible"
            X = transform(data.T_world_cam[v], backproject(data.depth[v], data.K))[m]
            Y = (data.nocs[v][m] - 0.5) * data.diagonal
            err = np.linalg.norm(X - Y, axis=1)
            assert err.max() < 2e-3 * data.diagonal, err.max()


def _warp_error(data, i, j, T_j):
    """Median NOCS error after warping view j into view i with view i's depth."""
    m = data.mask[i]
    X = transform(data.T_world_cam[i], backproject(data.depth[i], data.K))[m]
    uv, z = project(X, data.K, T_j)
    h, w = data.mask.shape[1:]
    u, v = np.rint(uv[:, 0]).astype(int), np.rint(uv[:, 1]).astype(int)
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    u, v, z = u[inside], v[inside], z[inside]
    src = data.nocs[i][m][inside]
    # Only points that view j actually sees (not hidden behind another part).
    seen = data.mask[j][v, u] & (np.abs(data.depth[j][v, u] - z) < 0.02 * data.diagonal)
    err = np.linalg.norm(data.nocs[j][v, u][seen] - src[seen], axis=1)
    return np.median(err), seen.mean()


@pytest.mark.parametrize("category", CATEGORIES)
def test_multiview_warp_reproduces_nocs(rendered, category):
    for data in _instances(rendered[category]):
        for i in range(len(data.rgb) - 1):
            med, seen = _warp_error(data, i, i + 1, data.T_world_cam[i + 1])
            assert seen > 0.5
            # Nearest-pixel sampling: within about one pixel's footprint.
            assert med < 0.012, med


def test_multiview_warp_detects_a_wrong_pose(rendered):
    data = _instances(rendered["car"])[0]
    wrong = data.T_world_cam[1].copy()
    wrong[:3, 3] += [0.05, 0.0, 0.0]
    good, _ = _warp_error(data, 0, 1, data.T_world_cam[1])
    bad, _ = _warp_error(data, 0, 1, wrong)
    assert bad > 3 * good


def _interior(mask):
    return cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)


def _sample(img, uv, interp=cv2.INTER_LINEAR):
    u = uv[:, 0].astype(np.float32)[:, None]
    v = uv[:, 1].astype(np.float32)[:, None]
    return cv2.remap(img.astype(np.float32), u, v, interp, borderMode=cv2.BORDER_CONSTANT,
                     borderValue=-1)[:, 0]


def _photometric(data, i, j, depth):
    """Median absolute RGB difference (0..255) of view j warped into view i with ``depth``.

    Over the pixels of view i that view j sees (decided with the true depth,
    so that a wrong depth cannot pick its pixels), away from silhouettes,
    which are anti-aliased against each view's own background.
    """
    m = _interior(data.mask[i])
    X_true = transform(data.T_world_cam[i], backproject(data.depth[i], data.K))[m]
    uv_true, z_true = project(X_true, data.K, data.T_world_cam[j])
    seen = (_sample(_interior(data.mask[j]), uv_true, cv2.INTER_NEAREST) > 0) & (
        np.abs(_sample(data.depth[j], uv_true, cv2.INTER_NEAREST) - z_true)
        < 0.01 * data.diagonal)
    X = transform(data.T_world_cam[i], backproject(depth, data.K))[m]
    uv, _ = project(X, data.K, data.T_world_cam[j])
    warped = _sample(data.rgb[j], uv)
    ok = seen & (warped >= 0).all(1)
    return np.median(np.abs(warped[ok] - data.rgb[i][m][ok].astype(np.float32)))


@pytest.mark.parametrize("category", CATEGORIES)
def test_texture_is_fixed_to_the_object(rendered, category):
    # The photometric loss relies on it: with the right depth, a nearby
    # view warped into this one looks like it; with a wrong depth it does not.
    goods = []
    for data in _instances(rendered[category]):
        good = _photometric(data, 0, 1, data.depth[0])
        bad = _photometric(data, 0, 1, data.depth[0] * 1.15)
        assert bad > 1.3 * good, (good, bad)
        goods.append(good)
    # What is left comes from view-dependent highlights and resampling.
    assert np.mean(goods) < 8, goods


@pytest.mark.parametrize("category", CATEGORIES)
def test_keypoints_project_onto_their_nocs(rendered, category):
    near, total, hidden_ok, hidden = 0, 0, 0, 0
    for data in _instances(rendered[category]):
        h, w = data.mask.shape[1:]
        kp_world = (data.keypoints_nocs - 0.5) * data.diagonal
        for v in range(len(data.rgb)):
            uv_true, z = project(kp_world, data.K, data.T_world_cam[v])
            kp = data.keypoints[v]
            assert np.allclose(kp[:, :2], uv_true, atol=1e-3)
            for k, (u, vv, vis) in enumerate(kp):
                ui, vi = int(round(u)), int(round(vv))
                inside = 0 <= ui < w and 0 <= vi < h
                if vis:
                    total += 1
                    assert inside
                    # Corner keypoints sit on the silhouette: look one pixel around.
                    ys, xs = slice(max(vi - 1, 0), vi + 2), slice(max(ui - 1, 0), ui + 2)
                    err = np.linalg.norm(data.nocs[v][ys, xs] - data.keypoints_nocs[k], axis=-1)
                    if (data.mask[v][ys, xs] & (err < 0.03)).any():
                        near += 1
                elif inside:
                    hidden += 1
                    # Hidden: something lies in front of it along its pixel.
                    if data.mask[v][vi, ui] and data.depth[v][vi, ui] < z[k] - 0.01:
                        hidden_ok += 1
    assert total > 0 and near / total > 0.85, (near, total)
    assert hidden == 0 or hidden_ok / hidden > 0.8, (hidden_ok, hidden)
