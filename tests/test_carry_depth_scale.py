"""scripts/carry_depth_scale.py: the new card's scale times the reference's large / small fit."""
import importlib.util
import json
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location(
    "carry_depth_scale", Path(__file__).parents[1] / "scripts" / "carry_depth_scale.py")
carry = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(carry)


def _card(path: Path, scale: float, **extra) -> Path:
    path.write_text(json.dumps({"format": "draco-model/1", **extra, "depth_calibration": {
        "scale": scale, "fitted_on": "data/car:val", "method": "median"}}))
    return path


def test_known_answer_and_the_rest_of_the_card_kept(tmp_path):
    card = _card(tmp_path / "m.json", 0.96, sha256="ab")
    same = _card(tmp_path / "ship-small.json", 0.95)
    full = _card(tmp_path / "ship.json", 0.98)
    assert carry.main([str(card), str(same), str(full)]) == 0
    out = json.loads(card.read_text())
    assert out["depth_calibration"]["scale"] == pytest.approx(0.96 * 0.98 / 0.95, rel=1e-12)
    assert out["depth_calibration"]["method"].startswith("median; then times 0.9800 / 0.9500")
    assert out["depth_calibration"]["fitted_on"] == "data/car:val"
    assert out["sha256"] == "ab" and out["format"] == "draco-model/1"
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "m.json", "ship-small.json", "ship.json"]      # no temp file left


def test_the_same_graph_gets_the_reference_scale(tmp_path):
    # A card fitted exactly as the reference's small fit carries the large fit over unchanged.
    card = _card(tmp_path / "m.json", 0.9632)
    carry.main([str(card), str(_card(tmp_path / "s.json", 0.9632)),
                str(_card(tmp_path / "f.json", 0.9806))])
    assert json.loads(card.read_text())["depth_calibration"]["scale"] == pytest.approx(0.9806)


def test_a_card_without_a_scale_is_one_line_and_nothing_written(tmp_path, capsys):
    card = _card(tmp_path / "m.json", 0.96)
    before = card.read_text()
    bare = tmp_path / "bare.json"
    bare.write_text(json.dumps({"format": "draco-model/1"}))
    assert carry.main([str(card), str(bare), str(_card(tmp_path / "f.json", 0.98))]) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "bare.json" in err and "depth_calibration" in err
    assert card.read_text() == before
