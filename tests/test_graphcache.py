"""The per-machine cache of ONNX Runtime's optimised graphs (draco_cli.graphcache)."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("onnxruntime")

from draco_cli import graphcache  # noqa: E402
from draco_cli.runtime import Model, ModelError  # noqa: E402


def _outputs(model: Model) -> list[np.ndarray]:
    x = np.random.default_rng(3).uniform(0, 1, (2, 3, 64, 64)).astype(np.float32)
    return model._session_run(x)


def _entries(folder):
    return sorted(p.name for p in folder.iterdir() if p.is_file()) if folder.is_dir() else []


def test_cached_graph_gives_the_same_outputs(tiny_models, tmp_path, monkeypatch):
    monkeypatch.setenv(graphcache.CACHE_ENV, "off")
    plain = _outputs(Model(str(tiny_models["full"])))
    folder = tmp_path / "cache"
    monkeypatch.setenv(graphcache.CACHE_ENV, str(folder))
    first = Model(str(tiny_models["full"]))          # optimises and writes the entry
    [entry] = _entries(folder)
    assert entry.endswith(".onnx") and not entry.startswith(".")
    loaded = []
    real = graphcache.entry_path

    def spy(*args):
        loaded.append(real(*args))
        return loaded[-1]

    monkeypatch.setattr(graphcache, "entry_path", spy)
    second = Model(str(tiny_models["full"]))         # loads the entry
    assert loaded and loaded[0].name == entry and _entries(folder) == [entry]
    for a, b, c in zip(plain, _outputs(first), _outputs(second)):
        assert np.array_equal(a, b) and np.array_equal(a, c)


def test_damaged_entry_is_rebuilt(tiny_models, tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv(graphcache.CACHE_ENV, str(folder))
    Model(str(tiny_models["full"]))
    [entry] = [p for p in folder.iterdir() if p.is_file()]
    size = entry.stat().st_size
    entry.write_bytes(b"not a graph")
    model = Model(str(tiny_models["full"]))
    assert entry.stat().st_size == size and _outputs(model)[0].shape == (2, 1, 64, 64)


def test_unwritable_cache_costs_nothing_but_time(tiny_models, tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("a file where the cache folder would be")
    monkeypatch.setenv(graphcache.CACHE_ENV, str(blocker / "draco"))
    assert _outputs(Model(str(tiny_models["full"])))[2].shape == (2, 3, 64, 64)
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        monkeypatch.setenv(graphcache.CACHE_ENV, str(ro))
        Model(str(tiny_models["full"]))
        assert _entries(ro) == [] or _entries(ro)[0].endswith(".onnx")   # root may write
        assert not [n for n in _entries(ro) if n.endswith(".tmp")]
    finally:
        ro.chmod(0o700)


def test_a_bad_model_is_still_one_model_error(tmp_path, tiny_models, monkeypatch):
    monkeypatch.setenv(graphcache.CACHE_ENV, str(tmp_path / "cache"))
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"garbage")
    card = tiny_models["full"].with_suffix(".json").read_text()
    import json

    from draco_cli.files import sha256
    c = json.loads(card)
    c["sha256"] = sha256(bad)
    bad.with_suffix(".json").write_text(json.dumps(c))
    with pytest.raises(ModelError, match="ONNX Runtime cannot load it"):
        Model(str(bad))
    assert not [n for n in _entries(tmp_path / "cache") if n.endswith(".tmp")]


def test_key_separates_what_changes_the_graph(monkeypatch, tmp_path):
    names = {graphcache.entry_name("ab" * 32, level, version, cpu)
             for level in ("all", "basic") for version in ("1.32.0", "1.33.0")
             for cpu in ("x86_64|avx2", "x86_64|avx2 avx512f")}
    assert len(names) == 8
    monkeypatch.setenv(graphcache.CACHE_ENV, "off")
    assert graphcache.cache_dir() is None
    monkeypatch.delenv(graphcache.CACHE_ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert graphcache.cache_dir() == tmp_path / "draco"


def test_a_hashed_file_is_hashed_again_only_when_it_changed(tmp_path, monkeypatch):
    monkeypatch.setenv(graphcache.CACHE_ENV, str(tmp_path / "cache"))
    model = tmp_path / "m.onnx"
    model.write_bytes(b"graph one")
    calls = []

    def digest(path):
        calls.append(path)
        import hashlib
        return hashlib.sha256(path.read_bytes()).hexdigest()

    first = graphcache.file_sha256(model, digest)
    assert graphcache.file_sha256(model, digest) == first and len(calls) == 1
    model.write_bytes(b"graph two")                 # same size, new content
    assert graphcache.file_sha256(model, digest) != first and len(calls) == 2
    monkeypatch.setenv(graphcache.CACHE_ENV, "off")
    graphcache.file_sha256(model, digest)
    graphcache.file_sha256(model, digest)
    assert len(calls) == 4
    assert not list((tmp_path / "cache").rglob("*.tmp"))


def test_a_changed_model_is_still_refused_by_its_card(tiny_models, tmp_path, monkeypatch):
    import json
    import shutil

    from draco_cli.runtime import resolve

    monkeypatch.setenv(graphcache.CACHE_ENV, str(tmp_path / "cache"))
    copy = tmp_path / "m.onnx"
    shutil.copy(tiny_models["full"], copy)
    card = json.loads(tiny_models["full"].with_suffix(".json").read_text())
    copy.with_suffix(".json").write_text(json.dumps(dict(card, file="m.onnx")))
    resolve(str(copy))                              # hashed and remembered
    data = bytearray(copy.read_bytes())
    data[-1] ^= 1
    copy.write_bytes(bytes(data))
    with pytest.raises(ModelError, match="sha256 differs"):
        resolve(str(copy))
