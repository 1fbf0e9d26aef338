"""The shipped car model on draco_cli/examples gives the outputs recorded before.

predict, pose and fuse run on the example photos; their PNGs, pose JSONs and PLYs
are compared with the files in tests/data/outputs (PLYs by a summary: they are
megabytes), recorded again in session 8 when the shipped cards turned on mirror
averaging (test_time.flip; before that, with the code of commit bdffdd4), in session
10 when they turned on mask snapping (test_time.grabcut), in session 30 when the car
model changed (session 29's MobileNetV2 car with its depth calibration) and in session 31
when it changed again (that car's weights averaged with its 3-epoch stage 2's, and its
GrabCut band read relative to each photo's highest mask probability), and in session 32
when its card turned on the crop pass for objects it zooms 1.5x or more (of the examples,
only airplane_c's, seen by the car model, is cropped), and in session 33 when its depth
scale was refitted on 800 cars (0.9632 -> 0.9806: depth maps, pose translations and sizes
change; masks and NOCS do not). Bytes are not
compared: ONNX Runtime's float kernels differ between CPUs. On an AMD machine 23 of
the 49 digests recorded on another machine did not match (every 16-bit depth and NOCS
map, the pose JSONs, the PLYs; masks and overlays matched), while one machine gives
the same bytes before and after a refactor. So rounding is allowed and a real change
is not (test_the_comparison_sees_a_change): a moved pixel, a threshold, a frame.
Record again only for an intended change of outputs: ``python tests/test_outputs_unchanged.py``.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from draco_cli.cli.app import main

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = sorted((ROOT / "draco_cli" / "examples").glob("*.png"))
K = "draco-synth-128"
REFERENCE = Path(__file__).resolve().parent / "data" / "outputs"
# What another CPU's float rounding may change: a few units in the last place of a
# 16-bit map, a pixel at a mask's edge now and then; far less than any real change.
LSB = 3                 # 16-bit maps: largest difference
SHARE = 0.002           # share of pixels (or mask pixels) allowed to differ at all
ANGLE_DEG, REL = 0.5, 0.005     # pose: rotation, and translation / size / score


def make_outputs(tmp: Path) -> Path:
    """Run predict, pose and fuse on the examples into tmp; returns tmp."""
    def run(*argv):
        code = main([str(a) for a in argv])
        assert code in (0, None), (argv, code)

    out = tmp / "maps"
    run("predict", *EXAMPLES, "--out-dir", out, "-m", "car", "--threads", "1", "-q")
    run("predict", EXAMPLES[3], "--out", tmp / "one.nocs.png", "--depth", tmp / "one.depth.png",
        "--mask", tmp / "one.mask.png", "-K", K, "--refine", "--threads", "1", "-q")
    for img in EXAMPLES:
        run("pose", img, "-K", K, "--out", tmp / f"{img.stem}.pose.json",
            "--overlay", tmp / f"{img.stem}.overlay.png", "--threads", "1")
    run("pose", EXAMPLES[3], "-K", K, "--nocs", out / f"{EXAMPLES[3].stem}.nocs.png",
        "--out", tmp / "given.pose.json", "--threads", "1")
    cars = [p for p in EXAMPLES if p.name.startswith("car")]
    run("fuse", *cars, "-o", tmp / "photos.ply", "--threads", "1", "-q")
    run("fuse", *sorted(out.glob("car_*.nocs.png")), "-o", tmp / "maps.ply", "--voxel", "0.01",
        "-q")
    return tmp


def outputs(folder: Path) -> dict[str, Path]:
    """{name relative to folder: path} of the outputs compared."""
    return {str(p.relative_to(folder)): p for p in sorted(folder.rglob("*"))
            if p.is_file() and p.suffix in (".png", ".ply", ".json")}


def ply_summary(path: Path) -> dict:
    """Point count, centroid, extent and mean colour of a PLY (what the test compares)."""
    from draco_cli.files import open3d

    cloud = open3d().io.read_point_cloud(str(path))
    pts, rgb = np.asarray(cloud.points), np.asarray(cloud.colors)
    return {"points": len(pts), "centroid": pts.mean(0).tolist(),
            "extent": (pts.max(0) - pts.min(0)).tolist(), "colour": rgb.mean(0).tolist()}


def _png_differences(got: np.ndarray, want: np.ndarray) -> list[str]:
    if got.shape != want.shape or got.dtype != want.dtype:
        return [f"shape/type {got.shape} {got.dtype} against {want.shape} {want.dtype}"]
    diff = np.abs(got.astype(np.int64) - want.astype(np.int64))
    if got.dtype == np.uint16:
        # Background is exactly 0 in both: a pixel changing side is a mask change.
        side = (got.reshape(*got.shape[:2], -1) > 0).any(-1) != \
            (want.reshape(*want.shape[:2], -1) > 0).any(-1)
        inside = ~side[..., None] if got.ndim == 3 else ~side
        problems = []
        if side.mean() > SHARE:
            problems.append(f"{side.mean():.2%} of pixels changed foreground/background")
        if (diff * inside).max() > LSB:
            problems.append(f"values off by up to {(diff * inside).max()} (allowed {LSB})")
        return problems
    share = (diff.reshape(*diff.shape[:2], -1) > 0).any(-1).mean()
    return [f"{share:.2%} of pixels differ"] if share > SHARE else []


def _rotation_deg(a, b) -> float:
    c = (np.trace(np.asarray(a).T @ np.asarray(b)) - 1) / 2
    return float(np.degrees(np.arccos(np.clip(c, -1, 1))))


def _json_differences(got, want, where: str = "") -> list[str]:
    """Differences between two JSON values beyond a CPU's rounding (rotations as angles)."""
    if isinstance(want, dict) and isinstance(got, dict):
        if got.keys() != want.keys():
            return [f"{where}: keys {sorted(got)} against {sorted(want)}"]
        out = []
        for k in want:
            if np.shape(want[k]) == (3, 3) and np.shape(got[k]) == (3, 3):   # a rotation
                if _rotation_deg(got[k], want[k]) > ANGLE_DEG:
                    out.append(f"{where}.{k}: turned by {_rotation_deg(got[k], want[k]):.2f} deg")
            else:
                out += _json_differences(got[k], want[k], f"{where}.{k}")
        return out
    if isinstance(want, list) and isinstance(got, list) and len(got) == len(want):
        return [d for i, (g, w) in enumerate(zip(got, want))
                for d in _json_differences(g, w, f"{where}[{i}]")]
    if isinstance(want, (int, float)) and isinstance(got, (int, float)) \
            and not isinstance(want, bool) and not isinstance(got, bool):
        ok = np.isclose(got, want, rtol=REL, atol=REL * 0.1)
        return [] if ok else [f"{where}: {got} against {want}"]
    return [] if got == want else [f"{where}: {got!r} against {want!r}"]


def differences(name: str, got: Path, want: Path) -> list[str]:
    """What is different between an output and its recorded reference."""
    from draco_cli.files import read_image

    if got.suffix == ".png":
        return _png_differences(read_image(got, keep_depth=True),
                                read_image(want, keep_depth=True))
    if got.suffix == ".ply":
        return _json_differences(ply_summary(got), json.loads(want.read_text()), name)
    read = lambda p: json.loads(p.read_text().replace(str(ROOT), "<repo>"))  # noqa: E731
    return _json_differences(read(got), read(want), name)


def test_outputs_match_the_recorded_ones(tmp_path, capsys):
    got = outputs(make_outputs(tmp_path))
    capsys.readouterr()
    want = {k.removesuffix(".summary.json") if k.endswith(".ply.summary.json") else k: p
            for k, p in outputs(REFERENCE).items()}
    assert got.keys() == want.keys()
    changed = {k: d for k in got if (d := differences(k, got[k], want[k]))}
    assert not changed, f"outputs changed: {changed}"


def test_the_comparison_sees_a_change(tmp_path):
    """A one-pixel shift of a NOCS map, a rotation of 2 deg and 2 % fewer points fail."""
    from draco_cli.files import read_image

    nocs = read_image(REFERENCE / "maps" / "car_a.nocs.png", keep_depth=True)
    assert not _png_differences(nocs, nocs)
    assert _png_differences(np.roll(nocs, 1, axis=1), nocs)
    bumped = nocs.astype(np.int64)
    bumped[nocs > 0] += LSB + 1
    assert _png_differences(np.clip(bumped, 0, 65535).astype(np.uint16), nocs)
    pose = json.loads((REFERENCE / "car_a.pose.json").read_text())
    a = np.radians(2.0)
    turn = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    turned = json.loads(json.dumps(pose))
    turned["rotation"] = (turn @ np.asarray(pose["rotation"])).tolist()
    assert not _json_differences(pose, pose) and _json_differences(turned, pose)
    cloud = json.loads((REFERENCE / "maps.ply.summary.json").read_text())
    assert not _json_differences(cloud, cloud)
    assert _json_differences({**cloud, "points": round(cloud["points"] * 0.98)}, cloud)


def record() -> None:
    """Write tests/data/outputs from the current code (an intended change of outputs)."""
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        made = make_outputs(Path(d))
        shutil.rmtree(REFERENCE, ignore_errors=True)
        for name, path in outputs(made).items():
            dest = REFERENCE / name
            dest.parent.mkdir(parents=True, exist_ok=True)
            if path.suffix == ".ply":
                dest.with_name(dest.name + ".summary.json").write_text(
                    json.dumps(ply_summary(path), indent=1) + "\n")
            elif path.suffix == ".json":
                dest.write_text(path.read_text().replace(str(ROOT), "<repo>"))
            else:
                shutil.copyfile(path, dest)
    print(f"recorded {REFERENCE}")


if __name__ == "__main__":
    record()
