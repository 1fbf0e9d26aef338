"""Training (PyTorch only): networks, warps, losses, data, the trainer.

Nothing outside this package imports torch; `draco predict/pose/fuse` run
the exported ONNX graph with ONNX Runtime.
"""
