"""The errors of draco: a DracoError is a problem with the user's input, anything else a bug.

The library raises subclasses with a one-line message that names the file or
option (files.DracoIOError, runtime.ModelError, dataset.DatasetError,
intrinsics.IntrinsicsError, refine.BoxError, shard.ShardError,
pose.DegenerateError, synth.generate.RenderError); the `draco` command prints
any of them that a command did not handle itself as
``draco <command>: error: <message>`` with exit code 2, never a traceback.
Any other exception (a ValueError from numpy, a KeyError) is a bug in draco:
one line that says so, exit code 1.

DracoError is not a ValueError on purpose: ``except DracoError`` must not
catch a bug and report it as bad input.
"""
from __future__ import annotations


class DracoError(Exception):
    """A problem with the user's input, described in one line naming the file or option."""
