"""draco: dense NOCS, object-centric depth and masks from RGB (DRACO, ICRA 2021).

Python API (imported lazily, so ``import draco_cli`` stays fast):

    from draco_cli import Model, read_photo, load_intrinsics, estimate_pose
    m = Model("car")                       # shipped model, ONNX Runtime on the CPU
    maps = m.predict([read_photo("car.jpg")])[0]   # depth, mask, nocs at the photo's size

    from draco_cli import load_dataset, load_instance, RenderSettings, render_dataset
"""
from __future__ import annotations

__version__ = "0.1.0"

_LAZY = {
    "Model": ("draco_cli.runtime", "Model"),
    "read_photo": ("draco_cli.files", "read_photo"),
    "load_intrinsics": ("draco_cli.intrinsics", "load_intrinsics"),
    "estimate_pose": ("draco_cli.pose", "estimate_pose"),
    "correspondences": ("draco_cli.pose", "correspondences"),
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
