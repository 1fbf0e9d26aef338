"""Splitting one job over N machines: shard K of N takes every N-th item from K.

Used by `draco render --shard` (items: instances) and `draco predict --shard`
(items: batches of photos, since ONNX Runtime's sums depend on what shares a
batch): each item's output depends only on the item, so the shards' outputs
copied together equal one machine's run, byte for byte.
"""
from __future__ import annotations

import re
from typing import Sequence, TypeVar

from .errors import DracoError

T = TypeVar("T")


class ShardError(DracoError):
    """A --shard value that is not K/N with 0 <= K < N."""


def parse_shard(text: str) -> tuple[int, int]:
    """"K/N" -> (K, N) with 0 <= K < N."""
    m = re.fullmatch(r"\s*(\d+)\s*/\s*(\d+)\s*", text)
    if not m:
        raise ShardError(f"--shard: expected K/N such as 0/4, got {text!r}")
    k, n = int(m.group(1)), int(m.group(2))
    if n <= 0 or k >= n:
        raise ShardError(f"--shard: need 0 <= K < N, got {text!r}")
    return k, n


def in_shard(index: int, shard: tuple[int, int]) -> bool:
    """Item ``index`` belongs to shard (K, N): strided, so that shards get similar work
    whatever the item count."""
    return index % shard[1] == shard[0]


def take(items: Sequence[T], shard: tuple[int, int]) -> list[T]:
    """The items of shard (K, N), in their order."""
    return [x for i, x in enumerate(items) if in_shard(i, shard)]
