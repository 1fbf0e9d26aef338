"""benchmarks/: bad input (a model or a dataset that is not there) is one line naming it."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def one_line_error(args: list[str], name: str) -> str:
    r = subprocess.run([sys.executable, str(BENCHMARKS / f"{name}.py"), *args],
                       capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{name}: error: "), r.stderr
    return lines[0]


def test_real_photos_missing_model(tmp_path):
    (tmp_path / "carvana").mkdir()
    (tmp_path / "carvana" / "views.csv").write_text("image,car,view,azimuth_deg\n")
    missing = tmp_path / "nope.onnx"
    line = one_line_error(["--data", str(tmp_path), "--car-model", str(missing),
                           "--sources", "wild/car"], "real_photos")
    assert str(missing) in line


@pytest.mark.parametrize("name", ["grabcut_band", "pose_swap", "ransac_threshold"])
def test_dataset_benchmarks_not_a_dataset(name, tmp_path):
    assert str(tmp_path / "none") in one_line_error(["--data", str(tmp_path / "none")], name)
    assert "dataset.json" in one_line_error(["--data", str(tmp_path)], name)


def test_flip_cues_missing_model(tmp_path):
    missing = tmp_path / "nope.onnx"
    assert str(missing) in one_line_error(["--model", str(missing), "--out", str(tmp_path)],
                                          "flip_cues")


def test_background_cues_missing_model_and_not_a_realdev_folder(tmp_path):
    assert "carvana/views.csv" in one_line_error(["--data", str(tmp_path)], "background_cues")
    (tmp_path / "carvana").mkdir()
    (tmp_path / "carvana" / "views.csv").write_text("stem,car,view,azimuth_deg\n")
    missing = tmp_path / "nope.onnx"
    assert str(missing) in one_line_error(["--data", str(tmp_path), "--model", str(missing)],
                                          "background_cues")


def test_flip_cues_scene_needs_the_scene_stages(tmp_path):
    line = one_line_error(["--factors", "scene", "--out", str(tmp_path)], "flip_cues")
    assert "scene and background" in line


def test_flip_cues_studio_variant_draws_studio_scenes_and_restores_the_generator():
    sys.path.insert(0, str(BENCHMARKS))
    import numpy as np
    import flip_cues
    from draco_cli.synth import scene

    table = scene.SCENE_TYPES["car"]
    drawn = [scene.choose_weighted(np.random.default_rng(s), table) for s in range(40)]
    variant = dict.fromkeys(flip_cues.FACTORS, "as drawn")
    with flip_cues._patched(dict(variant, scene="studio"), "sedan"):
        rng = np.random.default_rng(0)
        assert {scene.choose_weighted(rng, table) for _ in range(40)} == {"studio"}
        assert rng.random() == _after(40, table)       # the same draws were taken
        assert scene.choose_weighted(np.random.default_rng(1), (("sky", 1.0),)) == "sky"
    with flip_cues._patched(variant, "sedan"):
        assert [scene.choose_weighted(np.random.default_rng(s), table)
                for s in range(40)] == drawn
    assert [scene.choose_weighted(np.random.default_rng(s), table) for s in range(40)] == drawn


def _after(n: int, table) -> float:
    """The next number of a seed-0 stream after n scene draws."""
    import numpy as np
    from draco_cli.synth import scene

    rng = np.random.default_rng(0)
    for _ in range(n):
        scene.choose_weighted(rng, table)
    return rng.random()


def test_flip_cues_large_signage_is_set_and_undone():
    sys.path.insert(0, str(BENCHMARKS))
    import numpy as np
    import flip_cues
    from draco_cli.synth import signage

    before = {k: getattr(signage, k) for k in flip_cues.LARGE_SIGNS}
    colour = signage.sign_colour
    variant = dict(dict.fromkeys(flip_cues.FACTORS, "as drawn"), signage="large")
    with flip_cues._patched(variant, "sedan"):
        assert {k: getattr(signage, k) for k in flip_cues.LARGE_SIGNS} == flip_cues.LARGE_SIGNS
        rng = np.random.default_rng(0)
        assert np.all(signage.sign_colour(rng) == flip_cues.LARGE_SIGN_GREY)
    assert {k: getattr(signage, k) for k in flip_cues.LARGE_SIGNS} == before
    assert signage.sign_colour is colour
