"""The `draco` command: a Typer app with one module per command.

Command modules import their heavy dependencies (Open3D, ONNX Runtime)
inside the command function, so `draco --help` stays fast. Errors the user
can fix are printed as one line, ``draco <command>: error: ...``, with exit
code 2 (bad input) or 1 (the work failed).
"""
from __future__ import annotations

import os
import sys

import typer

from .. import __version__
from . import evaluate as evaluate_cmd
from . import export as export_cmd
from . import fuse as fuse_cmd
from . import inspect as inspect_cmd
from . import models as models_cmd
from . import pose as pose_cmd
from . import predict as predict_cmd
from . import render as render_cmd
from . import train as train_cmd

app = typer.Typer(
    name="draco",
    help="Dense NOCS maps, object-centric depth and masks from RGB photos (DRACO), "
         "7-DoF pose and multiview fusion.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)
# Typer (0.27 on) carries its own copy of click; find its exception base from a
# public class rather than importing click.
_ClickException = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException")

app.command("render", help=render_cmd.HELP, epilog=render_cmd.EPILOG)(render_cmd.render)
app.command("inspect", help=inspect_cmd.HELP, epilog=inspect_cmd.EPILOG)(inspect_cmd.inspect)
app.command("predict", help=predict_cmd.HELP, epilog=predict_cmd.EPILOG)(predict_cmd.predict)
app.command("pose", help=pose_cmd.HELP, epilog=pose_cmd.EPILOG)(pose_cmd.pose)
app.command("fuse", help=fuse_cmd.HELP, epilog=fuse_cmd.EPILOG)(fuse_cmd.fuse)
app.command("train", help=train_cmd.HELP, epilog=train_cmd.EPILOG)(train_cmd.train)
app.command("models", help=models_cmd.HELP, epilog=models_cmd.EPILOG)(models_cmd.models)
app.command("export", help=export_cmd.HELP, epilog=export_cmd.EPILOG)(export_cmd.export)
app.command("evaluate", help=evaluate_cmd.HELP,
            epilog=evaluate_cmd.EPILOG)(evaluate_cmd.evaluate)
COMMANDS = tuple(c.name for c in app.registered_commands)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"draco {__version__}")
        raise typer.Exit()


VERBOSE_ENV = "DRACO_VERBOSE"      # = files.VERBOSE_ENV (files is not imported here: start-up time)


@app.callback()
def _root(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="Print the version and exit."),
          verbose: bool = typer.Option(False, "--verbose",
                                       help="Let native libraries (libpng, OpenCV, Open3D, "
                                            "ONNX Runtime) print their own warnings; "
                                            "otherwise only draco's one-line errors are "
                                            "shown.")) -> None:
    if verbose:
        os.environ[VERBOSE_ENV] = "1"


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that temporary files are removed on the way out."""


_TERMINATED = []      # set when SIGTERM arrived (Typer turns the exception into exit 130)


def _on_sigterm(signum, frame):
    _TERMINATED.append(signum)
    raise _Terminated()


def _restore(previous_sigterm, was_verbose: str | None) -> None:
    """Put back the SIGTERM handler and DRACO_VERBOSE as they were before main()."""
    import signal

    if previous_sigterm is not None:
        signal.signal(signal.SIGTERM, previous_sigterm)
    if was_verbose is None:
        os.environ.pop(VERBOSE_ENV, None)
    else:
        os.environ[VERBOSE_ENV] = was_verbose


def _say(args: list[str], message: str, code: int) -> int:
    """Print ``draco [<command>]: <message>`` on stderr; the exit code."""
    name = next((a for a in args if a in COMMANDS), None)
    print(f"draco{' ' + name if name else ''}: {message}", file=sys.stderr)
    return code


def _usage_error(e) -> int:
    """A click usage error as one line; its exit code."""
    ctx = getattr(e, "ctx", None)
    where = ctx.command_path if ctx is not None else "draco"
    message = " ".join(e.format_message().split())
    if not message:       # bare `draco`: the help (printed above) is the message
        message = ("no command given; `draco COMMAND --help` explains one of: "
                   + ", ".join(COMMANDS))
    print(f"{where}: error: {message}", file=sys.stderr)
    return e.exit_code


def _first_line(e: BaseException) -> str:
    lines = str(e).strip().splitlines()
    return lines[0] if lines else ""


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the app, turning usage errors into one line."""
    import signal
    import threading

    from ..errors import DracoError

    command = typer.main.get_command(app)
    args = list(sys.argv[1:] if argv is None else argv)
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    was_verbose = os.environ.get(VERBOSE_ENV)
    try:
        # Without standalone mode, click returns a command's exit code.
        rv = command.main(args=args, prog_name="draco", standalone_mode=False)
    except typer.Exit as e:
        return e.exit_code
    except DracoError as e:    # a bad input that the command did not report itself
        return _say(args, f"error: {' '.join(str(e).split())}", 2)
    except _Terminated:
        print("draco: terminated", file=sys.stderr)
        return 143
    except (typer.Abort, KeyboardInterrupt):
        print("draco: aborted", file=sys.stderr)
        return 130
    except _ClickException as e:
        return _usage_error(e)
    except Exception as e:     # not a DracoError: a bug in draco, not the user's input
        return _say(args, "internal error (a bug in draco, please report it): "
                    f"{type(e).__name__}: {_first_line(e)}", 1)
    finally:
        _restore(previous, was_verbose)
    if _TERMINATED:      # temporary files were removed on the way out
        _TERMINATED.clear()
        print("draco: terminated", file=sys.stderr)
        return 143
    return rv if isinstance(rv, int) else 0


if __name__ == "__main__":
    sys.exit(main())
