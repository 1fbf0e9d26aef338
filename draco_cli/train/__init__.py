"""Training (PyTorch only): networks, warps, losses, data, the trainer.

Nothing outside this package imports torch; `draco predict/pose/fuse` run
the exported ONNX graph with ONNX Runtime.
"""

# The stages of `draco train` that use the network (c3dpo trains its own model), and
# those among them that train the NOCS branch; here, without torch, for the CLI too.
STAGES = ("depth", "nocs", "supervised")
NOCS_STAGES = ("nocs", "supervised")
