"""Bad input to a benchmark is one line, as the `draco` command prints it.

Every benchmark ends with ``guard.run(main)``: a DracoError (a model that is
not there, a dataset folder that is not one, an unreadable photo) becomes
``<benchmark>: error: <message>`` with exit code 2; anything else stays a
traceback, because in a developer tool that is a bug to see.
"""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable


def run(main: Callable[[], None]) -> None:
    """Call main(); a DracoError exits with one line naming the benchmark."""
    try:
        main()
    except Exception as e:
        # Imported only now: the comparing benchmarks choose which draco_cli
        # (this tree's or an older commit's) to load, and this must not choose first.
        from draco_cli.errors import DracoError
        if not isinstance(e, DracoError):
            raise
        print(f"{Path(sys.argv[0]).stem}: error: {e}", file=sys.stderr)
        sys.exit(2)


def fail(message: str) -> None:
    """Bad arguments: ``<benchmark>: error: <message>``, exit code 2."""
    print(f"{Path(sys.argv[0]).stem}: error: {message}", file=sys.stderr)
    sys.exit(2)
