"""The inverse warp: exact on identity, reproduces a nearby view with true depth."""
from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from draco_cli.dataset import load_dataset, load_instance  # noqa: E402
from draco_cli.train.warp import inverse_warp, relative_pose  # noqa: E402


def _t(a, dtype=torch.float64):
    return torch.as_tensor(np.asarray(a), dtype=dtype)


def test_identity_pose_returns_the_source_exactly():
    src = torch.rand(2, 3, 9, 13, dtype=torch.float64)
    depth = torch.rand(2, 1, 9, 13, dtype=torch.float64) + 1.0
    K = _t([[10.0, 0, 6.0], [0, 10.0, 4.0], [0, 0, 1]])[None].repeat(2, 1, 1)
    out, valid = inverse_warp(src, depth, K, torch.eye(4, dtype=torch.float64)[None]
                              .repeat(2, 1, 1))
    assert torch.allclose(out, src, atol=1e-10) and bool(valid.all())


def test_true_depth_reproduces_the_target(rendered):
    info = load_dataset(rendered["car"])
    d = load_instance(info, info.instances[0])
    errs = {}
    for name, scale in (("true", 1.0), ("wrong", 1.2)):
        i, j = 3, 4
        tgt = _t(d.rgb[i]).permute(2, 0, 1)[None] / 255
        src = _t(d.rgb[j]).permute(2, 0, 1)[None] / 255
        depth = _t(d.depth[i])[None, None] * scale
        T = relative_pose(_t(d.T_world_cam[j])[None], _t(d.T_world_cam[i])[None])
        warped, valid = inverse_warp(src, depth, _t(d.K)[None], T)
        m = (_t(d.mask[i])[None, None] > 0) & (valid > 0)
        errs[name] = float(((warped - tgt).abs().mean(1, keepdim=True))[m].median())
    assert errs["true"] < 0.05, errs
    assert errs["wrong"] > 2 * errs["true"], errs


def test_warp_is_differentiable_in_depth():
    src = torch.rand(1, 3, 6, 7, dtype=torch.float64)
    depth = (torch.rand(1, 1, 6, 7, dtype=torch.float64) + 2).requires_grad_()
    K = _t([[5.0, 0, 3.0], [0, 5.0, 2.5], [0, 0, 1]])[None]
    T = torch.eye(4, dtype=torch.float64)[None].clone()
    T[0, 0, 3] = 0.05

    def f(dep):
        return inverse_warp(src, dep, K, T)[0].sum()

    assert torch.autograd.gradcheck(f, (depth,), eps=1e-6, atol=1e-4)
