"""draco: dense NOCS, object-centric depth and masks from RGB (DRACO, ICRA 2021).

Python API (imported lazily, so ``import draco_cli`` stays fast):

    from draco_cli import load_dataset, load_instance, RenderSettings, render_dataset
"""
from __future__ import annotations

__version__ = "0.1.0"

_LAZY = {
    "load_dataset": ("draco_cli.dataset", "load_dataset"),
    "load_instance": ("draco_cli.dataset", "load_instance"),
    "DatasetError": ("draco_cli.dataset", "DatasetError"),
    "RenderSettings": ("draco_cli.synth.generate", "RenderSettings"),
    "render_dataset": ("draco_cli.synth.generate", "render_dataset"),
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        return getattr(importlib.import_module(module), attr)
    raise AttributeError(f"module 'draco_cli' has no attribute {name!r}")
