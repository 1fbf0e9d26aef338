"""Carry a reference card's depth scale over to a new graph by the ratio of two fits.

    python scripts/carry_depth_scale.py CARD REF_SAME REF_FULL

CARD and REF_SAME hold depth scales fitted on the same small split (`draco export
--depth-calibration data/car`, 25 cars, minutes); REF_FULL is the reference graph's card
with its scale from a large fit (the shipped car: 800 cars of data/calib31-car, 17 minutes
in session 33, on a machine about twice as fast as session 36's). CARD's scale becomes

    s_card * s_ref_full / s_ref_same

so that the new graph keeps its depth change relative to the reference while the small
split's own bias (its 25 cars are smaller than the average car, which pulls a fit on them
low: docs/RESULTS.md, "Session 33") cancels. The card is rewritten in place with the
method recorded. For comparing candidates on val (session 36); a card that ships gets its
own large fit. A card without a depth scale is a one-line error, and nothing is written.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from draco_cli import files


def read(path: Path) -> dict:
    """The card at path (files.read_json: one-line errors for a missing or bad file);
    ValueError naming it unless it has a positive depth scale."""
    try:
        card = files.read_json(path)
    except files.DracoIOError as e:
        raise ValueError(str(e)) from None
    scale = (card.get("depth_calibration") or {}).get("scale") if isinstance(card, dict) else None
    if not (isinstance(scale, (int, float)) and not isinstance(scale, bool) and scale > 0):
        raise ValueError(f"{path}: no positive depth_calibration.scale, got {scale!r}")
    return card


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("card", type=Path)
    ap.add_argument("ref_same", type=Path, help="the reference card, fitted as CARD was")
    ap.add_argument("ref_full", type=Path, help="the reference card with its large fit")
    a = ap.parse_args(argv)
    try:
        card, same, full = read(a.card), read(a.ref_same), read(a.ref_full)
    except ValueError as e:
        print(f"carry_depth_scale: {e}", file=sys.stderr)
        return 1
    cal = card["depth_calibration"]
    s_card = cal["scale"]
    s_same, s_full = same["depth_calibration"]["scale"], full["depth_calibration"]["scale"]
    cal["scale"] = s_card * s_full / s_same
    cal["method"] = cal.get("method", "") + (
        f"; then times {s_full:.4f} / {s_same:.4f}: {a.ref_full}'s scale over its scale "
        f"fitted as this one ({a.ref_same})")
    files.write_json(a.card, card, sort_keys=False)      # temp file and rename
    print(f"{a.card}: depth scale {s_card:.4f} -> {cal['scale']:.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
