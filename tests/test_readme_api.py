"""Every Python block of the README's Python API section runs exactly as written."""
from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).parent.parent
SECTION = ROOT.joinpath("README.md").read_text().split("Python API:", 1)[1].split("\n## ", 1)[0]
BLOCKS = re.findall(r"```python\n(.*?)```", SECTION, re.S)


def test_the_section_shows_the_pipeline_calls():
    code = "\n".join(BLOCKS)
    for call in ("predict_maps(", "pose_from_photo(", "fuse_views("):
        assert call in code


@pytest.mark.parametrize("block", BLOCKS, ids=[f"block{i}" for i in range(len(BLOCKS))])
def test_readme_block_runs(block, tmp_path, monkeypatch, capsys):
    for p in (ROOT / "draco_cli" / "examples").glob("*.png"):
        shutil.copy(p, tmp_path)
    monkeypatch.chdir(tmp_path)
    exec(compile(block, "README.md", "exec"), {})
    capsys.readouterr()
    if "write_ply" in block:
        assert (tmp_path / "car.ply").stat().st_size > 1000


def test_pipeline_gives_the_cli_pose_json(tmp_path, capsys):
    """pose_from_photo's record is the JSON draco pose writes, byte for byte."""
    import json

    from draco_cli.cli.app import main
    from draco_cli.pipeline import pose_from_photo

    photo = ROOT / "draco_cli" / "examples" / "car_b.png"
    assert main(["pose", str(photo), "-K", "draco-synth-128", "--out",
                 str(tmp_path / "p.json")]) == 0
    capsys.readouterr()
    record = pose_from_photo(photo, "draco-synth-128")
    assert (tmp_path / "p.json").read_text() == json.dumps(record.to_json(), indent=1) + "\n"
