"""benchmarks/: bad input (a model or a dataset that is not there) is one line naming it."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from clitools import benchmark_error

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def test_real_photos_missing_model(tmp_path):
    (tmp_path / "carvana").mkdir()
    (tmp_path / "carvana" / "views.csv").write_text("image,car,view,azimuth_deg\n")
    missing = tmp_path / "nope.onnx"
    line = benchmark_error(["--data", str(tmp_path), "--car-model", str(missing),
                           "--sources", "wild/car"], "real_photos")
    assert str(missing) in line


@pytest.mark.parametrize("name", ["grabcut_band", "pose_swap", "ransac_threshold"])
def test_dataset_benchmarks_not_a_dataset(name, tmp_path):
    assert str(tmp_path / "none") in benchmark_error(["--data", str(tmp_path / "none")], name)
    assert "dataset.json" in benchmark_error(["--data", str(tmp_path)], name)


def test_flip_cues_missing_model(tmp_path):
    missing = tmp_path / "nope.onnx"
    assert str(missing) in benchmark_error(["--model", str(missing), "--out", str(tmp_path)],
                                          "flip_cues")


def test_background_cues_missing_model_and_not_a_realdev_folder(tmp_path):
    assert "carvana/views.csv" in benchmark_error(["--data", str(tmp_path)], "background_cues")
    (tmp_path / "carvana").mkdir()
    (tmp_path / "carvana" / "views.csv").write_text("stem,car,view,azimuth_deg\n")
    missing = tmp_path / "nope.onnx"
    assert str(missing) in benchmark_error(["--data", str(tmp_path), "--model", str(missing)],
                                          "background_cues")


def test_flip_cues_scene_needs_the_scene_stages(tmp_path):
    line = benchmark_error(["--factors", "scene", "--out", str(tmp_path)], "flip_cues")
    assert "scene and background" in line


def test_isolate_variants_checks_its_own_arguments_and_passes_the_rest(tmp_path):
    assert "--passes 0: must be at least 1" in benchmark_error(["--passes", "0"],
                                                              "isolate_variants")
    assert "--keep -1: must be at least 0" in benchmark_error(["--keep", "-1"],
                                                             "isolate_variants")
    (tmp_path / "carvana").mkdir()
    (tmp_path / "carvana" / "views.csv").write_text("image,car,view,azimuth_deg\n")
    missing = tmp_path / "nope.onnx"
    r = subprocess.run([sys.executable, str(BENCHMARKS / "isolate_variants.py"), "--variant",
                        "maps", "--", "--data", str(tmp_path), "--car-model", str(missing),
                        "--sources", "wild/car"], capture_output=True, text=True)
    assert r.returncode == 2 and str(missing) in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_real_photos_synth_reads_only_the_split_asked_for(rendered, monkeypatch):
    import argparse

    import numpy as np

    from draco_cli.dataset import load_dataset
    from draco_cli.maps import Maps

    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import real_photos

    class Stand:
        def maps(self, photo, focal):
            h, w = photo.shape[:2]
            return Maps(np.ones((h, w)), np.ones((h, w)), np.full((h, w, 3), 0.5))

        def pose(self, maps, K):
            return None

    info = load_dataset(rendered["car"])
    for split, names in (("val", info.split("val")), (None, info.instances)):
        args = argparse.Namespace(synth_every=4, synth_split=split)
        _, r = real_photos.synth(rendered["car"], {"car": Stand()}, args)
        stems = {rec["stem"].split("/")[0] for rec in r["records"]}
        assert stems == set(names) and r["n"] == len(r["records"]) > 0
