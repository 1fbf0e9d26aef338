"""A training checkpoint without its optimizer state: the weights kept in git.

    python scripts/keep_weights.py runs/RUN/checkpoint.pt models/NAME.pt

OUT holds every field of CKPT but "optimizer" (network config, training config, step,
weights), about a third of the file, and is what `draco train --init` and `draco export` take.
Written to a temporary file and renamed, so an interrupted run leaves no half file.
"""
from __future__ import annotations

import io
import sys
from pathlib import Path

import torch

from draco_cli import files


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        print("usage: keep_weights.py CKPT OUT", file=sys.stderr)
        return 2
    src, out = Path(args[0]), Path(args[1])
    try:
        ckpt = torch.load(src, map_location="cpu", weights_only=False)
    except (OSError, RuntimeError) as e:
        print(f"{src}: cannot read the checkpoint ({e})", file=sys.stderr)
        return 1
    if not isinstance(ckpt, dict) or "model" not in ckpt:
        print(f"{src}: not a draco training checkpoint (no 'model')", file=sys.stderr)
        return 1
    ckpt.pop("optimizer", None)
    buf = io.BytesIO()
    torch.save(ckpt, buf)
    try:
        files.atomic_write_bytes(out, buf.getvalue())   # temp file, rename; removed on failure
    except OSError as e:
        print(f"{out}: cannot write ({e})", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
