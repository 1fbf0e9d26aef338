"""benchmarks/ensemble.py: a model ensembled with itself is the model; mask and NOCS weights
are honoured, also for a member of another input size."""
from __future__ import annotations

import importlib.util
import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("onnxruntime")

from draco_cli.runtime import Model  # noqa: E402

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "ensemble.py"
# As `python benchmarks/ensemble.py` would, so that its `import guard` finds benchmarks/.
sys.path.insert(0, str(SCRIPT.parent))
spec = importlib.util.spec_from_file_location("ensemble", SCRIPT)
ensemble = importlib.util.module_from_spec(spec)
spec.loader.exec_module(ensemble)


def _photos(n=2, seed=0):
    rng = np.random.default_rng(seed)
    return [rng.random((48, 80, 3)).astype(np.float32) for _ in range(n)]


def _at_size(path: Path, tmp_path: Path, size: int) -> str:
    """The same graph with a card asking for another input size."""
    out = tmp_path / f"{path.stem}-{size}.onnx"
    shutil.copy(path, out)
    card = json.loads(path.with_suffix(".json").read_text())
    card["input"]["size"] = [size, size]
    out.with_suffix(".json").write_text(json.dumps(card))
    return str(out)


def test_a_model_with_itself_is_the_model(tiny_models):
    full = str(tiny_models["full"])
    cls = ensemble.ensemble_class([full], np.array([0.3, 0.7]), np.array([0.6, 0.4]))
    alone, both = Model(full, threads=1), cls(full, threads=1)
    for a, b in zip(alone.predict(_photos()), both.predict(_photos())):
        for key in ("depth", "mask", "nocs"):
            np.testing.assert_allclose(b[key], a[key], atol=1e-5)


def test_weights_pick_each_output_across_sizes(tiny_models, tmp_path):
    # fg's mask says foreground everywhere, full's does not: the mask mean shows the weights.
    full, fg = str(tiny_models["full"]), _at_size(tiny_models["fg"], tmp_path, 96)
    face = Model(full, threads=1)
    x = np.ascontiguousarray(np.stack([face._letterbox(p)[0] for p in _photos()])
                             .transpose(0, 3, 1, 2), dtype=np.float32)
    depth, mask, nocs = face._session_run(x)
    only_face = ensemble.ensemble_class([fg], np.array([1.0, 0.0]), np.array([1.0, 0.0]))
    got = only_face(full, threads=1)._session_run(x)
    for a, b in zip(got, (depth, mask, nocs)):
        np.testing.assert_allclose(a, b, atol=1e-6)
    halves = ensemble.ensemble_class([fg], np.array([0.5, 0.5]), np.array([1.0, 0.0]))
    d2, m2, n2 = halves(full, threads=1)._session_run(x)
    assert m2.shape == mask.shape
    assert np.all(m2 > 0.5 * mask + 0.49)          # fg's half is about 0.5 everywhere
    np.testing.assert_allclose(d2, depth, atol=1e-6)   # depth and NOCS from the face only
    np.testing.assert_allclose(n2, nocs, atol=1e-6)
