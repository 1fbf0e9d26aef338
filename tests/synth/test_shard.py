"""`draco render --shard K/N`: shards copied together are one machine's render, byte for byte."""
from __future__ import annotations

import shutil

import pytest
from clitools import file_digests

from draco_cli.cli.app import main
from draco_cli.shard import ShardError, parse_shard, take


def test_take_is_strided():
    assert take(list(range(7)), (1, 3)) == [1, 4]
    assert sorted(sum((take(list(range(7)), (k, 3)) for k in range(3)), [])) == list(range(7))


def _render(out, *extra):
    assert main(["render", "-c", "car", "-n", "5", "--views", "2", "--size", "40x32",
                 "--seed", "9", "-q", "--out", str(out), *extra]) == 0


def test_shards_merge_to_the_single_run(tmp_path):
    _render(tmp_path / "one")
    merged = tmp_path / "merged"
    for k in range(3):
        part = tmp_path / f"part{k}"
        _render(part, "--shard", f"{k}/3")
        owned = sorted(p.name for p in part.iterdir() if p.is_dir())
        assert owned == [f"car_{i:05d}" for i in range(5) if i % 3 == k]
        shutil.copytree(part, merged, dirs_exist_ok=True)
    assert file_digests(merged) == file_digests(tmp_path / "one")
    assert (merged / "dataset.json").read_bytes() == (tmp_path / "one" / "dataset.json"
                                                      ).read_bytes()


def test_rendering_into_a_shard_folder_completes_it(tmp_path):
    _render(tmp_path / "one")
    _render(tmp_path / "part", "--shard", "1/2")
    _render(tmp_path / "part")
    assert file_digests(tmp_path / "part") == file_digests(tmp_path / "one")


@pytest.mark.parametrize("text", ["3/3", "1", "-1/2", "a/b", "0/0"])
def test_bad_shard(text, tmp_path, capsys):
    with pytest.raises(ShardError, match="--shard"):
        parse_shard(text)
    code = main(["render", "-c", "car", "-n", "2", "--out", str(tmp_path / "x"),
                 "--shard", text])
    err = capsys.readouterr().err
    assert code == 2 and "--shard" in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "x").exists()
