"""Helpers the tests share: run a command in-process, check a one-line error (of draco or of
a benchmark), hash a tree, compare two renders of the same scenes, copy a model with its card
changed."""
from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

from draco_cli.cli.app import main


def run(argv, capsys):
    """(exit code, stdout, stderr) of `draco ARGV...` run in this process."""
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def one_line(err: str, *words: str) -> None:
    """err is one non-empty line, no traceback, holding every word."""
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err, err
    for w in words:
        assert w in err, (w, err)


def benchmark_error(args: list, name: str) -> str:
    """The one stderr line of `python benchmarks/NAME.py ARGS...`, which must exit with 2 and
    a line starting "NAME: error: "."""
    script = Path(__file__).resolve().parents[1] / "benchmarks" / f"{name}.py"
    r = subprocess.run([sys.executable, str(script), *map(str, args)],
                       capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{name}: error: "), r.stderr
    return lines[0]


def file_digests(folder: Path) -> dict[str, str]:
    """{relative path: sha256} of every file under folder (hidden ones included)."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(Path(folder).rglob("*")) if p.is_file()}


def background_only_differences(a: Path, b: Path) -> int:
    """How many views differ between renders a and b of the same scenes, after checking
    that every mask, depth and NOCS map is the same byte for byte and that the RGB
    changed off the object, not on it (reflections may move its paint a little)."""
    import cv2
    import numpy as np

    differ = 0
    for p in sorted(Path(a).rglob("*.rgb.png")):
        q = Path(b) / p.relative_to(a)
        for kind in ("mask", "depth", "nocs"):
            assert Path(str(p).replace(".rgb.", f".{kind}.")).read_bytes() == \
                Path(str(q).replace(".rgb.", f".{kind}.")).read_bytes()
        x, y = cv2.imread(str(p)).astype(int), cv2.imread(str(q)).astype(int)
        mask = cv2.imread(str(p).replace(".rgb.", ".mask."), 0) > 0
        inner = cv2.erode(mask.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
        if (x != y).any():
            differ += 1
            assert np.abs(x - y)[inner].mean() < np.abs(x - y)[~mask].mean() + 1
    return differ


def model_copy(model: Path, folder: Path, name: str, **card_fields) -> Path:
    """A copy of the exported model (.onnx + card) as folder/name.onnx, its card's
    top-level fields replaced by card_fields."""
    import json
    import shutil

    copy = Path(folder) / f"{name}.onnx"
    shutil.copy(model, copy)
    card = json.loads(Path(model).with_suffix(".json").read_text())
    card.update(card_fields, file=copy.name)
    copy.with_suffix(".json").write_text(json.dumps(card))
    return copy


def small_evaluate(model: Path, data: Path, out: Path, *flags: str) -> dict:
    """`draco evaluate` of model on every 8th test view of data (no bootstrap), into out;
    the model row of its metrics.json summary."""
    import json

    code = main(["evaluate", "--model", str(model), "--data", str(data), "--split", "test",
                 "--align-split", "val", "--every", "8", "--resamples", "0", "-q",
                 "--out", str(out), *flags])
    assert code == 0
    return json.loads((Path(out) / "metrics.json").read_text())["summary"]["model"]
