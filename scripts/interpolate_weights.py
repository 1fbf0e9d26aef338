"""Weight-space interpolation between a model and its fine-tuned descendant.

    python scripts/interpolate_weights.py BASE FINETUNED OUT --alpha 0.5
    python scripts/interpolate_weights.py BASE OTHER OUT --alpha 1 --only nocs_decoder,nocs_head

OUT gets theta = (1 - alpha) * BASE + alpha * FINETUNED for every floating-point
tensor of the two checkpoints' "model" state (with --only, for the tensors of the named
modules; the rest are BASE's), and FINETUNED's other fields (network config, training
config, step), with "interpolation" recorded in its training config so that the exported
card says what the weights are. `draco export OUT ...` or `draco train --init OUT` then
take it like any run's checkpoint. `--alpha 1 --only ...` grafts one network's branch onto
another's (session 17: a retrained encoder with the shipped car's NOCS branch).

Why: fine-tuning the shipped car further on renders raised val and lowered the
real-photo figures (docs/RESULTS.md, session 13). Averaging a fine-tuned model's
weights with its starting point ("WiSE-FT", Wortsman et al., CVPR 2022) is reported
to keep much of the fine-tuning's in-distribution gain while losing less robustness
off the training distribution; both checkpoints here share one initialisation, which
is what makes their weights averageable.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch


def module_of(name: str) -> str:
    """The top-level module a state-dict entry belongs to ("encoder.layer1.0.w" -> "encoder")."""
    return name.split(".")[0]


def interpolate(base: dict, tuned: dict, alpha: float, only: tuple[str, ...] = ()) -> dict:
    """Checkpoint dict: tuned's fields, with model = (1 - alpha) base + alpha tuned;
    with ``only`` (top-level module names), base's tensors outside those modules."""
    a, b = base["model"], tuned["model"]
    if a.keys() != b.keys():
        raise ValueError(f"the two checkpoints' tensors differ: "
                         f"{sorted(a.keys() ^ b.keys())[:5]}")
    model = {}
    for k, t in b.items():
        if a[k].shape != t.shape:
            raise ValueError(f"{k}: shape {tuple(a[k].shape)} against {tuple(t.shape)}")
        if only and module_of(k) not in only:
            model[k] = a[k].clone()
        elif t.is_floating_point():
            model[k] = torch.lerp(a[k].float(), t.float(), alpha).to(t.dtype)
        else:   # integer buffers (counters) are not averageable: the fine-tuned one is kept
            model[k] = t.clone()
    out = {k: v for k, v in tuned.items() if k not in ("model", "optimizer")}
    out["model"] = model
    record = {"alpha": alpha, "base_step": base.get("step"),
              "base_train_out": base.get("train", {}).get("out")}
    if only:
        record["only"] = list(only)
    out["train"] = dict(tuned.get("train", {}), interpolation=record)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("base", type=Path)
    ap.add_argument("finetuned", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--alpha", type=float, required=True,
                    help="0: BASE's weights, 1: FINETUNED's")
    ap.add_argument("--only", default="",
                    help="comma-separated top-level modules (e.g. nocs_decoder,nocs_head) "
                         "to interpolate; the others stay BASE's")
    args = ap.parse_args(argv)
    if not 0.0 <= args.alpha <= 1.0:
        ap.error("--alpha: must be in [0, 1]")
    only = tuple(m for m in args.only.split(",") if m)
    try:
        base, tuned = (torch.load(p, map_location="cpu", weights_only=False)
                       for p in (args.base, args.finetuned))
        if base.get("net") != tuned.get("net"):
            raise ValueError("the two checkpoints' network configs differ")
        unknown = sorted(set(only) - {module_of(k) for k in tuned["model"]})
        if unknown:
            raise ValueError(f"--only: no module {', '.join(unknown)} in {args.finetuned}")
        ckpt = interpolate(base, tuned, args.alpha, only)
    except (OSError, ValueError, KeyError) as e:
        print(f"interpolate_weights: {e}", file=sys.stderr)
        return 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_name(args.out.name + ".tmp")
    torch.save(ckpt, tmp)
    tmp.replace(args.out)
    print(f"{args.out}: alpha {args.alpha} between {args.base} and {args.finetuned}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
