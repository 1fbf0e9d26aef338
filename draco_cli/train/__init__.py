"""Training (PyTorch only): networks, warps, losses, data, the trainer.

Nothing outside this package imports torch; `draco predict/pose/fuse` run
the exported ONNX graph with ONNX Runtime.
"""

# The stages of `draco train` that use the network (c3dpo trains its own model), and
# those among them that train the NOCS branch; here, without torch, for the CLI too.
STAGES = ("depth", "nocs", "supervised")
NOCS_STAGES = ("nocs", "supervised")
# The encoders of train.nets.NetConfig.encoder.
ENCODERS = ("resnet", "mobilenetv2")


def nocs_only_problem(stage: str, nocs_trains_encoder: bool) -> str | None:
    """Why --nocs-only cannot go with these options (None when it can): it trains the
    NOCS branch alone, so it needs a stage that trains that branch, detached from the
    encoder."""
    if stage not in NOCS_STAGES or nocs_trains_encoder:
        return f"needs --stage {' or '.join(NOCS_STAGES)}, without --nocs-trains-encoder"
    return None
