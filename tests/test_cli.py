"""End to end through the `draco` command: render, inspect, one-line errors."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from draco_cli.cli.app import main


def run(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_help_is_fast_and_imports_no_heavy_module():
    code = ("import sys, draco_cli.cli.app as a\n"
            "try:\n    a.main(['--help'])\nexcept SystemExit:\n    pass\n"
            "heavy = [m for m in ('torch', 'open3d', 'onnxruntime', 'skimage') if m in sys.modules]\n"
            "print('HEAVY', heavy)\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60)
    assert "render" in res.stdout and "HEAVY []" in res.stdout, res.stdout + res.stderr


def test_console_script_version():
    exe = Path(sys.executable).with_name("draco")
    if not exe.exists():
        pytest.skip("console script not installed in this environment")
    res = subprocess.run([str(exe), "--version"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and res.stdout.startswith("draco ")


def test_executable_exit_code_output_and_exit_handlers(tmp_path):
    """`python -m draco_cli` (= the `draco` executable's run()) skips interpreter teardown:
    its exit code, printed output and atexit handlers must survive that."""
    code = ("import atexit, sys\n"
            f"atexit.register(lambda: open({str(tmp_path / 'handler')!r}, 'w').write('ran'))\n"
            "sys.argv = ['draco'] + sys.argv[1:]\n"
            "from draco_cli.cli.app import run\nrun()\n")
    ok = subprocess.run([sys.executable, "-c", code, "models"], capture_output=True,
                        text=True, timeout=120)
    assert ok.returncode == 0 and "car" in ok.stdout, ok.stderr
    assert (tmp_path / "handler").read_text() == "ran"
    bad = subprocess.run([sys.executable, "-m", "draco_cli", "predict",
                          str(tmp_path / "missing.png"), "--out", str(tmp_path / "n.png")],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2
    assert bad.stderr.strip().endswith("missing.png: file not found"), bad.stderr
    assert not (tmp_path / "n.png").exists()


@pytest.mark.parametrize("args, registered", [
    (["predict", "x.png"], ("predict",)),
    (["--verbose", "pose", "--help"], ("pose",)),
    (["--help"], None),
    (["prdict"], None),          # a misspelt name: all, for click's "did you mean"
    ([], None),
])
def test_a_run_registers_only_its_command(args, registered):
    from draco_cli.cli import app

    assert app._invoked(args) == (registered or app.COMMANDS)


def test_one_command_app_keeps_the_subcommand(capsys):
    """With one command registered, `draco predict --help` is still the subcommand's."""
    code, out, _ = run(["predict", "--help"], capsys)
    assert code == 0 and "Usage: draco predict" in out


def test_render_then_inspect(tmp_path, capsys):
    out = tmp_path / "ds"
    code, _, err = run(["render", "--category", "airplane", "--instances", "2", "--views", "3",
                        "--size", "40x32", "--seed", "1", "--out", str(out)], capsys)
    assert code == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["airplane_00000", "airplane_00001",
                                                     "dataset.json"]
    code, stdout, err = run(["inspect", str(out), "--json", "--montage",
                             str(tmp_path / "m.png")], capsys)
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["views"] == 6 and summary["image_size"] == [40, 32]
    assert (tmp_path / "m.png").stat().st_size > 0


@pytest.mark.parametrize("args, needle", [
    (["--category", "boat"], "unknown category 'boat'"),
    (["--size", "0x64"], "--size: width and height must be positive"),
    (["--size", "big"], "--size: expected WIDTHxHEIGHT"),
    (["--instances", "0"], "--instances: must be positive"),
    (["--views", "-2"], "--views: must be positive"),
    (["--workers", "0"], "--workers: must be positive"),
    (["--instances", "many"], "Invalid value for '--instances'"),
])
def test_render_bad_arguments_one_line(tmp_path, capsys, args, needle):
    base = {"--category": "car", "--instances": "1", "--size": "32x32", "--views": "1",
            "--out": str(tmp_path / "o")}
    for k, v in zip(args[::2], args[1::2]):
        base[k] = v
    argv = ["render"] + [x for kv in base.items() for x in kv]
    code, _, err = run(argv, capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], err
    assert not (tmp_path / "o").exists()


def test_render_unwritable_folder(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code, _, err = run(["render", "-c", "car", "-n", "1", "--views", "1", "--size", "32x32",
                        "--out", str(blocker / "sub")], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and str(blocker) in err
    if os.geteuid() != 0:  # root may write anywhere
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
        code, _, err = run(["render", "-c", "car", "-n", "1", "--views", "1", "--size",
                            "32x32", "--out", str(ro / "x")], capsys)
        assert code == 2 and "cannot write" in err


def test_render_refuses_foreign_folder(tmp_path, capsys):
    (tmp_path / "keep.txt").write_text("precious")
    code, _, err = run(["render", "-c", "car", "-n", "1", "--views", "1", "--size", "32x32",
                        "--out", str(tmp_path)], capsys)
    assert code == 2 and "--overwrite" in err and len(err.strip().splitlines()) == 1
    assert (tmp_path / "keep.txt").read_text() == "precious"


def test_inspect_reports_a_broken_dataset(tmp_path, capsys):
    code, _, err = run(["inspect", str(tmp_path)], capsys)
    assert code == 2 and "dataset.json: file not found" in err
    assert len(err.strip().splitlines()) == 1


def test_verbose_switch_is_named_once():
    # app.py keeps its own copy of the name so that `draco --help` need not import files
    from draco_cli import files
    from draco_cli.cli import app

    assert app.VERBOSE_ENV == files.VERBOSE_ENV
