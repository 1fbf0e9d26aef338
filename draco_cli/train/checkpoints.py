"""Reading a PyTorch checkpoint a user names, with a one-line error when it is not one.

Here, in train/, because it needs torch; the CLI's argument checks call it only
for the options that take checkpoints (train, export, evaluate --c3dpo).
"""
from __future__ import annotations

import torch

from ..errors import DracoError


class CheckpointError(DracoError):
    """A file given as a checkpoint that torch cannot load or that lacks the expected keys."""


def read_checkpoint(path, keys: tuple[str, ...], what: str, name: str = "") -> dict:
    """The checkpoint at ``path`` as a dict holding ``keys``; ``what`` says in the
    message what was expected, ``name`` which option gave the path."""
    where = f"{name} {path}".strip()
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as e:        # pickle, zip and torch errors alike: not a checkpoint
        reason = str(e).splitlines()[0][:200] if str(e) else type(e).__name__
        raise CheckpointError(f"{where}: not a PyTorch checkpoint ({reason}); give {what}"
                              ) from None
    missing = [k for k in keys if not isinstance(state, dict) or k not in state]
    if missing:
        raise CheckpointError(f"{where}: not {what} (it lacks {', '.join(missing)})")
    return state
