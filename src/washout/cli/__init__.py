"""Command-line interface: a thin layer over the library.

``main(argv) -> int`` parses, dispatches to one subcommand module and turns every
:class:`~washout.errors.WashoutError` (and bad files) into one line on stderr with exit code 2;
tracebacks only with ``--debug``. Each subcommand lives in its own module ``washout.cli.NAME``
with ``register(subparsers)``, which adds its parser and sets ``func`` to a ``run(args) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings

from washout import __version__
from washout.errors import WashoutError

#: Subcommand modules, in the order ``washout --help`` lists them.
SUBCOMMANDS = ("simulate", "scenarios", "check", "optimize", "report", "pareto", "stream",
               "run", "replay")


class UsageError(WashoutError, ValueError):
    """A command-line option is missing, malformed or contradicts another one."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``washout: error: ...``, exit 2), as every other error."""

    def error(self, message):
        from washout._validate import printable

        self.exit(2, f"washout: error: {printable(message, 500)} (see `{self.prog} --help`)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="washout",
        description="Motion-cueing (washout) algorithms for motion simulators.",
    )
    parser.add_argument("--version", action="version", version=f"washout {__version__}")
    parser.add_argument(
        "--debug", action="store_true", help="show full tracebacks instead of one-line errors"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        try:
            module = importlib.import_module(f"washout.cli.{name}")
        except ModuleNotFoundError as exc:  # a subcommand not written yet
            if exc.name != f"washout.cli.{name}":
                raise
            continue
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the CLI with ``argv`` (default ``sys.argv[1:]``) and return the exit code."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed its message
        return int(exc.code or 0)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    debug = args.debug
    # Warnings are held until the command succeeds (a failed run prints its one error line and
    # nothing else), except for the long-running `stream` and `run`, which show them as they
    # come.
    held: list[str] = []
    immediate = args.command in ("stream", "run")

    def show_warning(message, category, filename, lineno, file=None, line=None):
        text = f"washout: warning: {_one_line(Warning(str(message)))}"
        if issubclass(category, RuntimeWarning) and "numpy" in str(filename):
            text = ("washout: warning: the computation overflowed or produced NaN "
                    f"({_one_line(Warning(str(message)))})")
        if immediate:
            print(text, file=sys.stderr)
        elif text not in held:
            held.append(text)

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always")
            warnings.showwarning = show_warning
            code = int(args.func(args) or 0)
            write_stdout()  # inside the error handling: a full disk is one line
    except KeyboardInterrupt:
        print("washout: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader of stdout went away (`washout ... | head`)
        _silence_broken_pipe()
        return 0
    except (WashoutError, OSError, ValueError) as exc:
        if debug:
            raise
        print(f"washout: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except Exception as exc:
        # A last line of defence: input that slipped past validation must still not give a
        # traceback. The message says it is ours (the fuzz tests fail on it) and how to see more.
        if debug:
            raise
        print(f"washout: error: internal error on this input ({type(exc).__name__}: "
              f"{_one_line(exc)}); rerun with --debug for the traceback, and please report it",
              file=sys.stderr)
        return 2
    for text in held:
        print(text, file=sys.stderr)
    return code


def write_stdout(text: str | None = None) -> None:
    """Write ``text`` to standard output (None: flush it), so that a failed write (``>
    /dev/full``) is one error line that names standard output, not ``[Errno 28]`` alone or an
    exception at exit."""
    try:
        if text is None:
            sys.stdout.flush()
        else:
            sys.stdout.write(text)
    except BrokenPipeError:
        raise
    except OSError as exc:
        if exc.filename is not None:
            raise
        raise OSError(exc.errno, exc.strerror or str(exc), "standard output") from None


def _one_line(exc: BaseException) -> str:
    from washout._validate import printable

    text = str(exc) or type(exc).__name__
    if isinstance(exc, OSError) and exc.filename and exc.strerror:
        text = f"{exc.strerror}: {exc.filename}"
    return printable(" ".join(text.split()), max_len=2000)


def _silence_broken_pipe() -> None:
    """After the reader of stdout went away (``washout ... | head``): point stdout at
    /dev/null so that the interpreter's final flush does not print a second error."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


def console_main() -> None:
    """Entry point of the ``washout`` console script."""
    sys.exit(main())
