"""benchmarks/flip_cues.py: its factors change what they say and are undone after."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import flip_cues  # noqa: E402
from clitools import background_only_differences  # noqa: E402


def test_flip_cues_studio_variant_draws_studio_scenes_and_restores_the_generator():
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
    from draco_cli.synth import scene

    rng = np.random.default_rng(0)
    for _ in range(n):
        scene.choose_weighted(rng, table)
    return rng.random()


def test_flip_cues_large_signage_is_set_and_undone():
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


def test_floor_edge_changes_only_the_floor(tmp_path):
    """The floor-edge variant ends the ground in a sharp circle: masks, depth and NOCS
    stay byte for byte, some views' pixels change, and none on the object."""
    from draco_cli.synth.generate import RenderSettings, render_dataset

    stages = ("framing", "scene", "background")
    for name, floor in (("a", "edge"), ("b", "as drawn")):
        variant = dict(dict.fromkeys(flip_cues.FACTORS, "as drawn"), floor=floor)
        with flip_cues._patched(variant, "sedan"):
            render_dataset(RenderSettings("car", 3, 6, 64, 64, seed=8, randomize=stages),
                           tmp_path / name, workers=1)
    assert background_only_differences(tmp_path / "a", tmp_path / "b") > 0


def test_white_wall_is_set_and_undone():
    from draco_cli.synth import backgrounds

    original = backgrounds.studio_background
    variant = dict(dict.fromkeys(flip_cues.FACTORS, "as drawn"), floor="edge-white")
    with flip_cues._patched(variant, "sedan"):
        img = backgrounds.studio_background(np.random.default_rng(0), 32, 24)
        assert abs(float(img.mean()) - flip_cues.WHITE_WALL) < 0.02
    assert backgrounds.studio_background is original
