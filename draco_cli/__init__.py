"""draco: dense NOCS, object-centric depth and masks from RGB (DRACO, ICRA 2021).

Python API (imported lazily, so ``import draco_cli`` stays fast): what the
commands do, as functions (draco_cli.pipeline; README, Python API):

    from draco_cli import predict_maps, pose_from_photo, fuse_views, write_ply
    for p in predict_maps(["car.jpg"], "car"):     # Maps: depth, mask, nocs, .foreground
        print(p.path, p.maps.foreground.sum())
    record = pose_from_photo("car.jpg", "K.json")  # record.to_json(): draco pose's JSON

and the pieces: Model, read_photo, load_intrinsics, estimate_pose, correspondences;

    from draco_cli import load_dataset, load_instance, RenderSettings, render_dataset
"""
from __future__ import annotations

__version__ = "0.1.0"

_LAZY = {
    "predict_maps": ("draco_cli.pipeline", "predict_maps"),
    "pose_from_photo": ("draco_cli.pipeline", "pose_from_photo"),
    "pose_overlay": ("draco_cli.pipeline", "pose_overlay"),
    "fuse_views": ("draco_cli.pipeline", "fuse_views"),
    "write_ply": ("draco_cli.fuse", "write_ply"),
    "Maps": ("draco_cli.maps", "Maps"),
    "DracoError": ("draco_cli.errors", "DracoError"),
    "Model": ("draco_cli.runtime", "Model"),
    "read_photo": ("draco_cli.files", "read_photo"),
    "load_intrinsics": ("draco_cli.geometry.intrinsics", "load_intrinsics"),
    "estimate_pose": ("draco_cli.geometry.pose", "estimate_pose"),
    "correspondences": ("draco_cli.geometry.pose", "correspondences"),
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
