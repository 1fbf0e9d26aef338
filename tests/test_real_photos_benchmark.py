"""benchmarks/real_photos.py: a model that is not there is a one-line error naming it."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "real_photos.py"


def test_missing_model_is_one_line(tmp_path):
    (tmp_path / "carvana").mkdir()
    (tmp_path / "carvana" / "views.csv").write_text("image,car,view,azimuth_deg\n")
    missing = tmp_path / "nope.onnx"
    r = subprocess.run([sys.executable, str(SCRIPT), "--data", str(tmp_path), "--car-model",
                        str(missing), "--sources", "wild/car"], capture_output=True, text=True)
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("real_photos: error: ")
    assert str(missing) in lines[0]
