"""Helpers the CLI tests share: run a command in-process, check a one-line error, hash a tree."""
from __future__ import annotations

import hashlib
from pathlib import Path

from draco_cli.cli.app import main


def run(argv, capsys):
    """(exit code, stdout, stderr) of `draco ARGV...` run in this process."""
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def one_line(err: str, *words: str) -> None:
    """err is one non-empty line, no traceback, holding every word."""
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err, err
    for w in words:
        assert w in err, (w, err)


def file_digests(folder: Path) -> dict[str, str]:
    """{relative path: sha256} of every file under folder (hidden ones included)."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(Path(folder).rglob("*")) if p.is_file()}
