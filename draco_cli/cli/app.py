"""The `draco` command: a Typer app with one module per command.

Command modules import their heavy dependencies (Open3D, ONNX Runtime)
inside the command function, so `draco --help` stays fast. Errors the user
can fix are printed as one line, ``draco <command>: error: ...``, with exit
code 2 (bad input) or 1 (the work failed).
"""
from __future__ import annotations

import importlib
import os
import sys

import typer

from .. import __version__

# One module per command, each with HELP, EPILOG and a function of the command's name.
# A run imports and registers only the command it runs (typer reads every parameter of
# every registered function at start-up: 20 ms of `draco predict`'s 0.5 s).
COMMANDS = ("render", "inspect", "predict", "pose", "fuse", "train", "models", "export",
            "evaluate")
# Typer (0.27 on) carries its own copy of click; find its exception base from a
# public class rather than importing click.
_ClickException = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException")


def build_app(commands: tuple[str, ...] = COMMANDS) -> typer.Typer:
    """The `draco` Typer app with the given commands (all of them by default)."""
    app = typer.Typer(
        name="draco",
        help="Dense NOCS maps, object-centric depth and masks from RGB photos (DRACO), "
             "7-DoF pose and multiview fusion.",
        no_args_is_help=True,
        add_completion=False,
        pretty_exceptions_enable=False,
        context_settings={"help_option_names": ["-h", "--help"]},
    )
    # The callback keeps one registered command a subcommand (`draco predict ...`).
    app.callback()(_root)
    for name in commands:
        module = importlib.import_module(f".{name}", __package__)
        app.command(name, help=module.HELP, epilog=module.EPILOG)(getattr(module, name))
    return app


def _invoked(args: list[str]) -> tuple[str, ...]:
    """The commands main() must register for args: the one named before any option other
    than --verbose, else all of them (help, --version, a misspelt name's suggestion)."""
    for a in args:
        if a == "--verbose":
            continue
        return (a,) if a in COMMANDS else COMMANDS
    return COMMANDS


def _version(value: bool) -> None:
    if value:
        typer.echo(f"draco {__version__}")
        raise typer.Exit()


VERBOSE_ENV = "DRACO_VERBOSE"      # = files.VERBOSE_ENV (files is not imported here: start-up time)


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

    args = list(sys.argv[1:] if argv is None else argv)
    command = typer.main.get_command(build_app(_invoked(args)))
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


def run() -> None:
    """The `draco` executable: main(), then exit without freeing every module (numpy, ONNX
    Runtime, OpenCV), a tenth of a one-photo `draco predict`. Exit handlers still run; a
    command that left threads running exits the usual way, which waits for them."""
    import atexit
    import threading

    code = main()
    if threading.active_count() > 1:
        sys.exit(code)
    atexit._run_exitfuncs()    # what interpreter shutdown would run: temporary files, pools
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):    # a closed pipe (`draco models | head -1`)
            pass
    os._exit(code)


if __name__ == "__main__":
    run()
