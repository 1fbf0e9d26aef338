"""Shared fixtures: small rendered datasets (a few seconds on 2 cores)."""
from __future__ import annotations

from pathlib import Path

import pytest

from draco_cli.synth.generate import RenderSettings, render_dataset

SMALL = {"car": RenderSettings("car", 3, 24, 96, 80, seed=7),
         "airplane": RenderSettings("airplane", 3, 24, 96, 80, seed=7)}


@pytest.fixture(scope="session")
def rendered(tmp_path_factory) -> dict[str, Path]:
    """{category: dataset root} rendered once per test session."""
    roots = {}
    for cat, settings in SMALL.items():
        root = tmp_path_factory.mktemp(f"ds-{cat}") / "data"
        render_dataset(settings, root, workers=1)
        roots[cat] = root
    return roots
