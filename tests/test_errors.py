"""Only input errors (DracoError) are exit 2; anything else is a bug: one line, exit 1."""
from __future__ import annotations

import pytest

from draco_cli import dataset, files, refine, runtime, shard
from draco_cli.geometry import intrinsics, pose
from draco_cli.cli.app import main
from draco_cli.errors import DracoError
from draco_cli.synth import generate


@pytest.mark.parametrize("cls", [files.DracoIOError, runtime.ModelError, dataset.DatasetError,
                                 intrinsics.IntrinsicsError, refine.BoxError, shard.ShardError,
                                 pose.DegenerateError, generate.RenderError])
def test_input_errors_are_draco_errors_not_value_errors(cls):
    assert issubclass(cls, DracoError) and not issubclass(cls, ValueError)


def test_a_bug_is_exit_1_and_says_so(monkeypatch, capsys, tmp_path):
    import draco_cli.fuse

    def broken(specs):
        raise ValueError("operands could not be broadcast")

    monkeypatch.setattr(draco_cli.fuse, "collect_views", broken)
    assert main(["fuse", str(tmp_path / "a.nocs.png"), "-o", str(tmp_path / "c.ply")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["draco fuse: internal error (a bug in draco, please report it): "
                   "ValueError: operands could not be broadcast"]


def test_an_input_error_is_exit_2(monkeypatch, capsys, tmp_path):
    import draco_cli.fuse

    def bad(specs):
        raise files.DracoIOError("x.png: not an image")

    monkeypatch.setattr(draco_cli.fuse, "collect_views", bad)
    assert main(["fuse", str(tmp_path / "a.nocs.png"), "-o", str(tmp_path / "c.ply")]) == 2
    assert capsys.readouterr().err.strip() == "draco fuse: error: x.png: not an image"
