"""Issue 15, data loss and output-path cases: every one through the `draco` command.

Each case asserts the exit code, a one-line error naming the problem, no
traceback, and that no file was lost, clobbered or half-written. Full disks
are simulated by making files._write_chunks write part of a file and raise
ENOSPC (the one function every staged write goes through).
"""
from __future__ import annotations

import errno
import fcntl
import os
import shutil
import struct
import zlib
from pathlib import Path

import pytest

from draco_cli import files
from clitools import file_digests, one_line, run  # noqa: E402


def full_disk(monkeypatch, after: int = 0):
    """Make the (after+1)-th staged write and every later one fail with ENOSPC, half-written."""
    calls = {"n": 0}
    real = files._write_chunks

    def write(f, chunks):
        calls["n"] += 1
        if calls["n"] > after:
            data = b"".join(chunks)
            f.write(data[: len(data) // 2])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(f, chunks)

    monkeypatch.setattr(files, "_write_chunks", write)
    return calls


def huge_png(path: Path, w: int = 60000, h: int = 60000) -> Path:
    """A small file whose PNG header claims w x h pixels (a decompression bomb's header)."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(
            ">I", zlib.crc32(kind + data))
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2,
                                                                        0, 0, 0))
                     + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b""))
    return path


@pytest.fixture
def dataset(rendered, tmp_path) -> Path:
    """A private copy of the small car dataset (tests may try to damage it)."""
    return Path(shutil.copytree(rendered["car"], tmp_path / "ds"))


def no_temps(folder: Path) -> None:
    left = [p.name for p in folder.rglob("*") if p.name.endswith(files.TMP_SUFFIX)
            or p.name.endswith(".tmp")]
    assert not left, left


# ---------------------------------------------------------------- render
def test_render_empty_out_is_refused_and_deletes_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "precious.txt").write_text("mine")
    (tmp_path / "sub").mkdir()
    code, _, err = run(["render", "-c", "car", "-n", "1", "--views", "2", "--size", "64x64",
                        "-o", "", "--overwrite"], capsys)
    assert code == 2
    one_line(err, "--out: empty path")
    assert (tmp_path / "precious.txt").read_text() == "mine" and (tmp_path / "sub").is_dir()


def test_render_overwrite_never_deletes_foreign_files(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "thesis.tex").write_text("mine")
    code, _, err = run(["render", "-c", "car", "-n", "1", "--views", "1", "--size", "32x32",
                        "-o", out, "--overwrite", "-q"], capsys)
    assert code == 2
    one_line(err, "not a draco dataset", "thesis.tex")
    assert (out / "thesis.tex").read_text() == "mine"
    # "-o ." names the current folder explicitly: the same rule holds there.
    code, _, err = run(["render", "-c", "car", "-n", "1", "--views", "1", "--size", "32x32",
                        "-o", str(out) + "/.", "--overwrite", "-q"], capsys)
    assert code == 2 and (out / "thesis.tex").exists()


def test_second_render_into_a_locked_folder_fails_in_one_line(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    fd = os.open(out / ".draco-render.lock", os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)   # as a running render holds it
        code, _, err = run(["render", "-c", "car", "-n", "1", "--views", "1", "--size",
                            "32x32", "-o", out, "-q"], capsys)
    finally:
        os.close(fd)
    assert code == 2
    one_line(err, "another draco render is writing into this folder")
    assert sorted(p.name for p in out.iterdir()) == [".draco-render.lock"]
    # Once the lock is free the render runs, and leaves no lock file behind.
    code, _, err = run(["render", "-c", "car", "-n", "1", "--views", "1", "--size", "32x32",
                        "-o", out, "-q", "--randomize", "none"], capsys)
    assert code == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["car_00000", "dataset.json"]


def test_concurrent_renders_one_wins_the_other_says_so(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "draco_cli", "render", "-c", "car", "-n", "2", "--views", "2",
           "--size", "32x32", "-o", str(out), "-q", "--randomize", "none"]
    procs = [subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    for code, err in results:
        assert "Traceback" not in err, err
    assert 0 in [c for c, _ in results]
    for code, err in results:
        if code != 0:
            assert code == 2 and "another draco render" in err, err
    assert sorted(p.name for p in out.iterdir()) == ["car_00000", "car_00001", "dataset.json"]


def test_kill_9_of_a_two_worker_render_leaves_no_noise(tmp_path):
    """The workers of a render whose parent is killed leave quietly (they used to print a
    BrokenPipe traceback each, and the resource tracker a leaked-semaphore warning)."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "draco_cli", "render", "-c", "car", "-n",
                             "40", "--views", "12", "--size", "64x64", "-o", str(out), "-q",
                             "--workers", "2"], stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and not any(
            p.is_dir() and p.name.startswith("car_") for p in out.glob("car_*")):
        time.sleep(0.2)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    time.sleep(3)                       # the workers notice within half a second
    # stderr is shared by the parent, its workers and the tracker: read once all are gone
    group = subprocess.run(["pgrep", "-g", str(proc.pid)], capture_output=True, text=True)
    assert group.stdout.strip() == "", "workers left running"
    err = proc.stderr.read()
    assert "Traceback" not in err and "leaked" not in err, err


def test_render_on_a_full_disk_is_one_line(tmp_path, capsys, monkeypatch):
    import draco_cli.synth.generate as gen

    def boom(*a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(gen, "write_view", boom)
    code, _, err = run(["render", "-c", "car", "-n", "1", "--views", "1", "--size", "32x32",
                        "-o", tmp_path / "out", "-q", "--randomize", "none"], capsys)
    assert code == 1
    one_line(err, "No space left on device")


# ---------------------------------------------------------------- inspect
@pytest.mark.parametrize("option", ["--instances", "--views"])
@pytest.mark.parametrize("value", ["0", "-1"])
def test_inspect_counts_must_be_positive(rendered, tmp_path, capsys, option, value):
    code, _, err = run(["inspect", rendered["car"], "--montage", tmp_path / "m.png", option,
                        value], capsys)
    assert code == 2
    one_line(err, option, "at least 1")
    assert not (tmp_path / "m.png").exists()


def test_inspect_views_beyond_the_dataset_are_refused(rendered, tmp_path, capsys):
    code, _, err = run(["inspect", rendered["car"], "--montage", tmp_path / "m.png",
                        "--views", "999"], capsys)
    assert code == 2
    one_line(err, "--views", "24 views per instance")


def test_inspect_montage_paths(dataset, tmp_path, capsys):
    before = file_digests(dataset)
    cases = [(tmp_path / "nodir" / "m.png", "folder"),
             (tmp_path, "is a folder"),
             (dataset / "car_00000" / "000.rgb.png", "inside the dataset"),
             (dataset / "dataset.json", "")]
    for target, words in cases:
        code, _, err = run(["inspect", dataset, "--montage", target], capsys)
        assert code == 2, err
        one_line(err, "--montage", words)
    assert not (tmp_path / "nodir").exists()
    assert file_digests(dataset) == before
    # Beside the dataset's files (not replacing one) is fine.
    code, _, err = run(["inspect", dataset, "--montage", dataset / "montage.png",
                        "--instances", "1", "--views", "1"], capsys)
    assert code == 0, err and (dataset / "montage.png").is_file()


def test_inspect_montage_on_a_full_disk(rendered, tmp_path, capsys, monkeypatch):
    target = tmp_path / "m.png"
    target.write_bytes(b"old montage")
    full_disk(monkeypatch)
    code, _, err = run(["inspect", rendered["car"], "--montage", target, "--instances", "1",
                        "--views", "1"], capsys)
    assert code == 1
    one_line(err, str(target), "No space left on device")
    assert target.read_bytes() == b"old montage"
    no_temps(tmp_path)


# ---------------------------------------------------------------- predict
torch_needed = pytest.mark.skipif(
    __import__("importlib").util.find_spec("torch") is None, reason="tiny models need torch")


@torch_needed
def test_predict_output_equal_to_input_is_refused(tiny_models, rendered, tmp_path, capsys):
    img = tmp_path / "x.png"
    shutil.copy(rendered["car"] / "car_00000" / "000.rgb.png", img)
    before = img.read_bytes()
    model = tiny_models["full"]
    for argv in (["--out", img], ["--out", tmp_path / "n.png", "--depth", img],
                 ["--out", tmp_path / "n.png", "--mask", tmp_path / "x.png"],
                 ["--out", tmp_path / "n.png", "--depth", tmp_path / "d.png", "--mask",
                  tmp_path / "d.json"],
                 ["--out", model]):
        code, _, err = run(["predict", img, *argv, "--model", model, "-q"], capsys)
        assert code == 2, argv
        one_line(err)
        assert "is also an input" in err or "the same file" in err, err
    assert img.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.png"]
    # --out-dir holding the photo as <stem>.rgb.png: writing would replace it.
    d = tmp_path / "d"
    d.mkdir()
    shutil.copy(img, d / "car.rgb.png")
    code, _, err = run(["predict", d / "car.rgb.png", "--out-dir", d, "--model", model, "-q"],
                       capsys)
    assert code == 2
    one_line(err, "car.rgb.png", "is also an input")
    assert (d / "car.rgb.png").read_bytes() == before and len(list(d.iterdir())) == 1


@torch_needed
def test_predict_outputs_of_one_run_must_differ(tiny_models, rendered, tmp_path, capsys):
    src = rendered["car"] / "car_00000" / "000.rgb.png"
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        shutil.copy(src, tmp_path / sub / "img.png")
    model = tiny_models["full"]
    cases = [
        (["predict", tmp_path / "a/img.png", tmp_path / "b/img.png", "--out-dir",
          tmp_path / "d"], "would both write"),
        (["predict", tmp_path / "a/img.png", tmp_path / "a/img.png", "--out-dir",
          tmp_path / "d"], "given twice"),
        (["predict", tmp_path / "a/img.png", "--out", tmp_path / "m.png", "--depth",
          tmp_path / "m.png", "--mask", tmp_path / "m.png"], "the same file"),
        (["predict", tmp_path / "a/img.png", "--out-dir", tmp_path / "d", "--depth",
          tmp_path / "x.png"], "--depth goes with --out"),
        (["predict", tmp_path / "a/img.png", "--out-dir", tmp_path / "d", "--mask",
          tmp_path / "x.png"], "--mask goes with --out"),
        (["predict", tmp_path / "a/img.png", "--out", tmp_path], "is a folder"),
        (["predict", tmp_path / "a/img.png", "--out", tmp_path / "nodir" / "n.png"],
         "does not exist"),
    ]
    for argv, words in cases:
        code, _, err = run([*argv, "--model", model, "-q"], capsys)
        assert code == 2, (argv, err)
        one_line(err, words)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b"]


@torch_needed
@pytest.mark.parametrize("batch", ["0", "-1"])
def test_predict_batch_must_be_positive(tiny_models, rendered, tmp_path, capsys, batch):
    code, _, err = run(["predict", rendered["car"] / "car_00000" / "000.rgb.png", "--out",
                        tmp_path / "n.png", "--batch", batch, "--model", tiny_models["full"]],
                       capsys)
    assert code == 2
    one_line(err, "--batch", "at least 1")


@torch_needed
@pytest.mark.parametrize("after", [0, 4, 7])
def test_predict_out_dir_on_a_full_disk_keeps_nothing_new(tiny_models, rendered, tmp_path,
                                                         capsys, monkeypatch, after):
    imgs = sorted((rendered["car"] / "car_00000").glob("00[0-1].rgb.png"))
    out = tmp_path / "o"
    out.mkdir()
    (out / "000.nocs.png").write_bytes(b"an older result")
    before = file_digests(out)
    full_disk(monkeypatch, after)
    code, _, err = run(["predict", *imgs, "--out-dir", out, "--raw", "--model",
                        tiny_models["full"], "-q"], capsys)
    assert code == 1
    one_line(err, "No space left on device", str(out))
    assert ".draco-tmp" not in err                   # the final name, not the temporary one
    assert file_digests(out) == before                     # nothing new, the old file intact


@torch_needed
def test_predict_into_a_new_folder_on_a_full_disk_leaves_no_folder(tiny_models, rendered,
                                                                   tmp_path, capsys,
                                                                   monkeypatch):
    full_disk(monkeypatch, 2)
    code, _, err = run(["predict", rendered["car"] / "car_00000" / "000.rgb.png",
                        "--out-dir", tmp_path / "new" / "o", "--model", tiny_models["full"],
                        "-q"], capsys)
    assert code == 1 and not (tmp_path / "new" / "o").exists()


@torch_needed
def test_predict_single_on_a_full_disk_keeps_old_files(tiny_models, rendered, tmp_path,
                                                      capsys, monkeypatch):
    for name in ("n.png", "d.png", "d.json", "m.png"):
        (tmp_path / name).write_bytes(b"old " + name.encode())
    before = file_digests(tmp_path)
    full_disk(monkeypatch, 2)
    code, _, err = run(["predict", rendered["car"] / "car_00000" / "000.rgb.png", "--out",
                        tmp_path / "n.png", "--depth", tmp_path / "d.png", "--mask",
                        tmp_path / "m.png", "--model", tiny_models["full"], "-q"], capsys)
    assert code == 1
    one_line(err, "No space left on device")
    assert file_digests(tmp_path) == before


@torch_needed
def test_predict_removes_temps_left_by_a_killed_run(tiny_models, rendered, tmp_path, capsys):
    import subprocess
    import sys

    out = tmp_path / "o"
    out.mkdir()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = out / f".000.npz.abc123.{dead.pid}{files.TMP_SUFFIX}"    # as kill -9 leaves it
    stale.write_bytes(b"x" * 1000)
    alive = out / f".000.npz.def456.{os.getppid()}{files.TMP_SUFFIX}"  # a running process's
    alive.write_bytes(b"y")
    mine = out / ".notes.txt"                                      # not ours at all
    mine.write_text("keep")
    code, _, err = run(["predict", rendered["car"] / "car_00000" / "000.rgb.png", "--out-dir",
                        out, "--raw", "--model", tiny_models["full"], "-q"], capsys)
    assert code == 0, err
    assert not stale.exists() and alive.exists() and mine.read_text() == "keep"
    assert (out / "000.npz").is_file()


@torch_needed
def test_huge_image_headers_are_refused_before_decoding(tiny_models, rendered, tmp_path,
                                                      capsys):
    bomb = huge_png(tmp_path / "bomb.png")
    model = tiny_models["fg"]
    folder = rendered["car"] / "car_00000"
    for argv in (["predict", bomb, "--out", tmp_path / "n.png", "--model", model, "-q"],
                 ["pose", bomb, "-K", "draco-synth-128", "--model", model],
                 ["fuse", bomb, "-o", tmp_path / "f.ply", "--model", model, "-q"]):
        code, _, err = run(argv, capsys)
        assert code == 2, argv
        one_line(err, "bomb.png", "60000x60000", "megapixels")
    nocs = huge_png(tmp_path / "bomb.nocs.png")
    code, _, err = run(["pose", folder / "000.rgb.png", "-K", folder / "cameras.json",
                        "--nocs", nocs, "--depth", folder / "000.depth.png"], capsys)
    assert code == 2
    one_line(err, "bomb.nocs.png", "megapixels")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bomb.nocs.png", "bomb.png"]


def test_image_header_sizes():
    import cv2
    import numpy as np

    img = np.zeros((7, 13, 3), np.uint8)
    for ext in (".png", ".jpg", ".bmp", ".webp", ".tiff"):
        ok, buf = cv2.imencode(ext, img)
        assert ok and files.image_header_size(buf.tobytes()) == (13, 7), ext
    assert files.image_header_size(b"not an image") is None


# ---------------------------------------------------------------- pose
def _pose_args(folder: Path) -> list:
    return ["pose", folder / "000.rgb.png", "-K", folder / "cameras.json", "--nocs",
            folder / "000.nocs.png", "--depth", folder / "000.depth.png"]


def test_pose_outputs_equal_to_inputs_are_refused(dataset, tmp_path, capsys):
    folder = dataset / "car_00000"
    before = file_digests(dataset)
    for argv in (["--overlay", folder / "000.rgb.png"], ["--out", folder / "000.nocs.png"],
                 ["--out", folder / "cameras.json"], ["--out", folder / "000.depth.json"],
                 ["--out", tmp_path / "p.json", "--overlay", tmp_path / "p.json"]):
        code, _, err = run([*_pose_args(folder), *argv], capsys)
        assert code == 2, argv
        one_line(err)
        assert "is also an input" in err or "the same file" in err, err
    assert file_digests(dataset) == before
    assert not (tmp_path / "p.json").exists()


def test_pose_writes_both_outputs_or_neither(dataset, tmp_path, capsys, monkeypatch):
    folder = dataset / "car_00000"
    (tmp_path / "o").mkdir()
    code, _, err = run([*_pose_args(folder), "--out", tmp_path / "o" / "ok.json",
                        "--overlay", tmp_path / "nodir" / "x.png"], capsys)
    assert code == 2
    one_line(err, "--overlay", "does not exist")
    assert not (tmp_path / "o" / "ok.json").exists()
    # The overlay's write fails (a full disk): the JSON already staged is not kept.
    (tmp_path / "o" / "ok.json").write_text("old")
    full_disk(monkeypatch, 1)
    code, _, err = run([*_pose_args(folder), "--out", tmp_path / "o" / "ok.json",
                        "--overlay", tmp_path / "o" / "x.png"], capsys)
    assert code == 1
    one_line(err, "x.png", "No space left on device")
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["ok.json"]
    assert (tmp_path / "o" / "ok.json").read_text() == "old"


# ---------------------------------------------------------------- fuse
def test_fuse_on_a_full_disk_keeps_the_old_cloud(rendered, tmp_path, capsys, monkeypatch):
    folder = rendered["car"] / "car_00000"
    target = tmp_path / "cloud.ply"
    code, _, err = run(["fuse", folder / "000.nocs.png", "-o", target, "-q"], capsys)
    assert code == 0, err
    before = target.read_bytes()
    import draco_cli.fuse as fuse_mod

    real = fuse_mod._open3d_write

    def truncated(tmp, points, colors):   # what Open3D does on a full disk: half, "success"
        assert real(tmp, points, colors)
        data = Path(tmp).read_bytes()
        Path(tmp).write_bytes(data[: len(data) // 2])
        return True

    monkeypatch.setattr(fuse_mod, "_open3d_write", truncated)
    code, out, err = run(["fuse", folder / "001.nocs.png", "-o", target, "-q"], capsys)
    assert code == 1 and "points" not in out
    one_line(err, "cloud.ply", "No space left on device", "old file is kept")
    assert target.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cloud.ply"]


def test_fuse_output_equal_to_an_input_is_refused(dataset, tmp_path, capsys):
    folder = dataset / "car_00000"
    before = file_digests(dataset)
    fake = tmp_path / "view.nocs.png"
    shutil.copy(folder / "000.nocs.png", fake)
    link = tmp_path / "view.ply"
    os.link(fake, link)               # the same file under a .ply name
    code, _, err = run(["fuse", link.with_name("view.nocs.png"), "-o", link, "-q"], capsys)
    assert code == 2
    one_line(err, "is also an input")
    assert file_digests(dataset) == before


def test_ply_writer_round_trips_through_open3d(tmp_path):
    import numpy as np
    import open3d as o3d

    from draco_cli.fuse import write_ply

    rng = np.random.default_rng(0)
    P, C = rng.random((50, 3)), rng.random((50, 3))
    write_ply(tmp_path / "a.ply", P, C)
    cloud = o3d.io.read_point_cloud(str(tmp_path / "a.ply"))
    assert np.allclose(np.asarray(cloud.points), P)
    assert np.abs(np.asarray(cloud.colors) - C).max() <= 0.5 / 255 + 1e-9


# ---------------------------------------------------------------- a real full disk
@pytest.fixture
def small_disk(tmp_path):
    """A 512 KiB tmpfs (needs root and mount rights; skipped elsewhere) and fill(), which
    takes up all of its free space."""
    import subprocess

    disk = tmp_path / "disk"
    disk.mkdir()
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=512k", "tmpfs", str(disk)],
                         capture_output=True)
    if res.returncode != 0:
        pytest.skip("cannot mount a small tmpfs here")

    def fill():
        fd = os.open(disk / "filler", os.O_WRONLY | os.O_CREAT | os.O_APPEND)
        try:
            while True:
                os.write(fd, b"\0" * 4096)
        except OSError:
            pass
        finally:
            os.close(fd)
    try:
        yield disk, fill
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True)


def test_real_full_disk_fuse_keeps_the_old_cloud(rendered, small_disk, capsys):
    disk, fill = small_disk
    folder = rendered["car"] / "car_00000"
    target = disk / "cloud.ply"
    code, _, err = run(["fuse", folder / "000.nocs.png", "-o", target, "-q"], capsys)
    assert code == 0, err
    before = target.read_bytes()
    fill()
    code, out, err = run(["fuse", folder, "-o", target, "-q"], capsys)
    assert code == 1 and not out
    one_line(err, "cloud.ply", "No space left on device")
    assert target.read_bytes() == before
    assert sorted(p.name for p in disk.iterdir()) == ["cloud.ply", "filler"]


def test_real_full_disk_inspect_and_render(rendered, small_disk, capsys):
    disk, fill = small_disk
    fill()
    code, _, err = run(["inspect", rendered["car"], "--montage", disk / "m.png"], capsys)
    assert code == 1
    one_line(err, "m.png", "No space left on device")
    code, _, err = run(["render", "-c", "car", "-n", "1", "--views", "1", "--size", "32x32",
                        "-o", disk / "ds", "-q", "--randomize", "none"], capsys)
    assert code != 0
    one_line(err, "No space left on device")
    assert sorted(p.name for p in disk.iterdir()) == ["filler"]


@torch_needed
def test_real_full_disk_predict_out_dir(tiny_models, rendered, small_disk, capsys):
    disk, fill = small_disk
    out = disk / "o"
    out.mkdir()
    fill()
    imgs = sorted((rendered["car"] / "car_00000").glob("00[0-2].rgb.png"))
    code, _, err = run(["predict", *imgs, "--out-dir", out, "--raw", "--model",
                        tiny_models["full"], "-q"], capsys)
    assert code == 1
    one_line(err, "No space left on device", str(out))
    assert list(out.iterdir()) == []


@torch_needed
def test_sigterm_mid_run_removes_the_staged_outputs(tiny_models, rendered, tmp_path, capsys,
                                                    monkeypatch):
    import signal

    out = tmp_path / "o"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    real, calls = files._write_chunks, {"n": 0}

    def write(f, chunks):
        calls["n"] += 1
        if calls["n"] == 3:
            os.kill(os.getpid(), signal.SIGTERM)     # as `kill PID` during the run
        real(f, chunks)

    monkeypatch.setattr(files, "_write_chunks", write)
    imgs = sorted((rendered["car"] / "car_00000").glob("00[0-1].rgb.png"))
    code, _, err = run(["predict", *imgs, "--out-dir", out, "--raw", "--model",
                        tiny_models["full"], "-q"], capsys)
    assert code == 143 and "terminated" in err and "Traceback" not in err
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]
