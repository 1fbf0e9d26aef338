"""The base of every error a user can fix (a bad file, option or dataset).

The library raises subclasses with a one-line message that names the file or
option (io.DracoIOError, runtime.ModelError, dataset.DatasetError,
camera.IntrinsicsError, synth.generate.RenderError); the `draco` command
prints any of them that a command did not handle itself as
``draco <command>: error: <message>`` with exit code 2, never a traceback.
"""
from __future__ import annotations


class DracoError(ValueError):
    """A problem with the user's input, described in one line naming the file or option."""
