"""C3DPO: rotation parameterisation, keypoint normalisation, losses, learning, CLI."""
from __future__ import annotations

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from draco_cli.train import c3dpo as C  # noqa: E402


def test_so3_exp_known_answer_and_orthonormal():
    w = torch.tensor([[0.0, 0.0, np.pi / 2], [0.3, -1.2, 2.0], [1e-9, 0, 0]], dtype=torch.float64)
    R = C.so3_exp(w)
    assert torch.allclose(R[0], torch.tensor([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]],
                                             dtype=torch.float64), atol=1e-12)
    eye = torch.eye(3, dtype=torch.float64).expand(3, 3, 3)
    assert torch.allclose(R @ R.transpose(1, 2), eye, atol=1e-12)
    assert torch.allclose(torch.linalg.det(R), torch.ones(3, dtype=torch.float64))
    assert torch.allclose(R[2], torch.eye(3, dtype=torch.float64), atol=1e-8)
    Q = C.random_rotations(64, torch.Generator().manual_seed(0))
    assert torch.allclose(Q @ Q.transpose(1, 2), torch.eye(3).expand(64, 3, 3), atol=1e-5)
    assert torch.allclose(torch.linalg.det(Q), torch.ones(64), atol=1e-5)


def test_normalise_keypoints_is_centred_unit_and_invertible():
    rng = np.random.default_rng(0)
    kp = np.concatenate([rng.uniform(0, 128, (5, 9, 2)), rng.integers(0, 2, (5, 9, 1))], -1)
    kp[:, :3, 2] = 1
    K = np.repeat(np.array([[[140.0, 0, 63.5], [0, 150.0, 60.0], [0, 0, 1]]]), 5, 0)
    n, vis, centre, scale = C.normalise_keypoints(kp, K)
    w = vis[..., None]
    assert np.allclose((n * w).sum(1), 0, atol=1e-5)
    assert np.allclose(((n ** 2).sum(-1) * vis).sum(1) / vis.sum(1), 1, atol=1e-5)
    assert np.allclose(n[~vis], 0)
    xy = centre[:, None] + scale[:, None, None] * n
    u = xy[..., 0] * 140 + 63.5
    assert np.allclose(u[vis], kp[..., 0][vis], atol=1e-3)


def test_pseudo_huber_is_quadratic_then_linear():
    d = torch.tensor([1e-4, 10.0])
    ph = C.pseudo_huber(d, 0.01)
    assert torch.isclose(ph[0], torch.tensor(0.5e-8), rtol=1e-3)
    assert torch.isclose(ph[1], torch.tensor(0.01 * 10.0), rtol=2e-3)


def _toy_views(n: int, seed: int = 0):
    """Orthographic views of a few rigid 3D shapes (K=8) under random rotations."""
    rng = np.random.default_rng(seed)
    base = rng.normal(size=(8, 3)) * [1.0, 0.5, 2.0]
    shapes = base + 0.1 * rng.normal(size=(4, 8, 3))
    R = C.random_rotations(n, torch.Generator().manual_seed(seed)).numpy().astype(np.float64)
    X = shapes[rng.integers(0, 4, n)]
    Y = X @ R.transpose(0, 2, 1)
    kp = Y[..., :2]
    kp = kp - kp.mean(1, keepdims=True)
    kp /= np.sqrt((kp ** 2).sum(-1).mean(1))[:, None, None]
    return kp.astype(np.float32), np.ones((n, 8), bool)


def test_c3dpo_learns_to_reproject_toy_shapes():
    torch.manual_seed(0)
    kp, vis = _toy_views(512)
    model = C.C3DPO(C.C3DPOConfig(n_keypoints=8, width=128, blocks=2))
    opt = torch.optim.Adam(model.parameters(), 2e-3)
    gen = torch.Generator().manual_seed(0)
    kp_t, vis_t = torch.from_numpy(kp), torch.from_numpy(vis)

    def reprojection():
        model.eval()
        with torch.no_grad():
            out = model(kp_t, vis_t)
            err = (out["Y"][..., :2] - out["Y"][..., :2].mean(1, keepdim=True) - kp_t).norm(dim=-1)
        model.train()
        return float(err.mean())

    before = reprojection()
    for step in range(300):
        idx = torch.randint(0, len(kp), (128,), generator=gen)
        loss = C.losses(model, kp_t[idx], vis_t[idx], gen)
        opt.zero_grad()
        loss["total"].backward()
        opt.step()
    after = reprojection()
    assert after < 0.35 * before and after < 0.25, (before, after)


def test_train_stage_c3dpo_cli(rendered, tmp_path, capsys):
    from draco_cli.cli.app import main

    out = tmp_path / "c3"
    code = main(["train", "--data", str(rendered["car"]), "--stage", "c3dpo", "--out", str(out),
                 "--epochs", "3", "--width", "64", "--batch-size", "16", "-q"])
    assert code == 0, capsys.readouterr().err
    metrics = json.loads((out / "metrics.json").read_text())
    for key in ("val_reprojection", "val_reprojection_px", "val_canonical_kp_error"):
        assert np.isfinite(metrics[key]), key
    model, state = C.load(out / "c3dpo.pt")
    assert model.cfg.n_keypoints == len(state["keypoint_names"])
