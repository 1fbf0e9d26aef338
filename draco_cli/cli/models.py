"""`draco models`: the models installed with the package and what they output."""
from __future__ import annotations

import json

import typer

HELP = "List the shipped models: category, input size, which outputs are trained, metrics."
EPILOG = "Example:\n\n  draco models --json"


def models(as_json: bool = typer.Option(False, "--json", help="Print as JSON.")) -> None:
    from ..runtime import ModelError, card_depth_scale, resolve, shipped_models

    rows = []
    for name, path in sorted(shipped_models().items()):
        try:
            _, card = resolve(str(path))
            outs = {k: v.get("trained", False) for k, v in card.get("outputs", {}).items()}
            rows.append({"name": name, "path": str(path), "category": card.get("category"),
                         "input_size": card.get("input", {}).get("size"), "outputs": outs,
                         "metrics": card.get("metrics", {}),
                         "int8": bool(card.get("quantization")),
                         "flip": bool(card.get("test_time", {}).get("flip")),
                         "depth_scale": card_depth_scale(card),
                         "ok": True})
        except ModelError as e:
            rows.append({"name": name, "path": str(path), "ok": False, "error": str(e)})
    if as_json:
        print(json.dumps(rows, indent=1))
        return
    if not rows:
        print("no models installed")
    for r in rows:
        if not r["ok"]:
            print(f"{r['name']:10s} BROKEN: {r['error']}")
            continue
        trained = ", ".join(k for k, v in r["outputs"].items() if v) or "none"
        untrained = ", ".join(k for k, v in r["outputs"].items() if not v)
        print(f"{r['name']:10s} {r['category']}, input {r['input_size']}, trained: {trained}"
              + (f" (not trained: {untrained})" if untrained else "")
              + (", INT8" if r["int8"] else "")
              + (", mirror-averaged (--no-flip: one pass)" if r["flip"] else "")
              + (f", depth x{r['depth_scale']:.3f} (calibrated)" if r["depth_scale"] != 1.0
                 else ""))
