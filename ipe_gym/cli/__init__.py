"""The ``ipe-gym`` command: wires the library's pieces together, adds nothing of its own.

``ipe-gym --plugin FILE COMMAND ...`` runs each FILE before the command (:mod:`ipe_gym.plugins`), so
a component it registers, e.g. a policy, is there for the command, its choices and its help. What
the plugins register is removed again when :func:`main` returns.

The grammar of each subcommand (its options, their types and help) is in
:mod:`ipe_gym.cli.data_commands` (demo, calibrate, render, collect, baseline, plot, export,
import) and :mod:`ipe_gym.cli.study_commands` (train, evaluate, benchmark, models, reproduce,
calibrate-realism), on the shared types and parser of :mod:`ipe_gym.cli.arguments`.
"""

from __future__ import annotations

import os

# headless machines render through EGL; this must be decided before MuJoCo is imported
if "DISPLAY" not in os.environ:
    os.environ.setdefault("MUJOCO_GL", "egl")

import argparse
import contextlib
import importlib.metadata
import sys
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn

from ipe_gym.cli.arguments import Parser
from ipe_gym.cli.data_commands import add_data_commands
from ipe_gym.cli.study_commands import add_study_commands
from ipe_gym.plugins import plugin_paths, plugins
from ipe_gym.runs import (
    CorruptFile,
    OtherSettings,
    OutputBusy,
    Terminated,
    interruption_message,
    termination_as_exception,
    user_error_message,
)

__all__ = ["USER_ERRORS", "build_parser", "main", "run_script", "version_line"]


def version_line() -> str:
    """What ``ipe-gym --version`` prints: ``ipe-gym <version>`` of the installed package's metadata."""
    try:
        return f"ipe-gym {importlib.metadata.version('ipe-gym')}"
    except importlib.metadata.PackageNotFoundError:  # imported from a source tree never installed
        return "ipe-gym (version unknown: the package is not installed; pip install -e .)"


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="ipe-gym", description="Quadrotors that feel ground, ceiling and wall.")
    parser.add_argument(
        "--version", action="version", version=version_line(), help="print the installed version and exit"
    )
    parser.add_argument(
        "--plugin",
        action="append",
        default=[],
        metavar="FILE",
        help="a Python file to run before the command, e.g. one registering a policy (repeatable; default: none)",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    add_data_commands(sub)
    add_study_commands(sub)
    return parser


# a user's mistake (a bad argument, a missing or damaged file, a busy output) is one line, no traceback
USER_ERRORS = (
    ValueError,
    FileNotFoundError,
    FileExistsError,
    NotADirectoryError,
    IsADirectoryError,
    PermissionError,
    OutputBusy,
    CorruptFile,
)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    with contextlib.ExitStack() as stack:
        try:
            stack.enter_context(plugins(plugin_paths(argv)))
        except USER_ERRORS as exc:
            print(f"ipe-gym: error: {user_error_message(exc)}", file=sys.stderr)
            return 2
        return _run(build_parser().parse_args(argv))


def run_script(main: Callable[[], int | None]) -> NoReturn:
    """Run an example's or a benchmark's ``main`` as ``ipe-gym`` runs a command: a user mistake
    (``USER_ERRORS``) is one ``<script>: error:`` line and exit code 2, and Ctrl-C or a termination
    signal one line and its conventional code, not a traceback."""
    with termination_as_exception():
        try:
            code = main()
        except (KeyboardInterrupt, Terminated) as exc:
            code = interruption_message(exc)[0]  # its text promises a resume that a script may not offer
            signal_name = "SIGTERM" if isinstance(exc, Terminated) else "SIGINT"
            print(f"{Path(sys.argv[0]).name}: interrupted by {signal_name}", file=sys.stderr)
        except USER_ERRORS as exc:
            print(f"{Path(sys.argv[0]).name}: error: {user_error_message(exc)}", file=sys.stderr)
            code = 2
    sys.exit(code or 0)


def _run(args: argparse.Namespace) -> int:
    # the handlers stay until the message is out: a second signal then cannot raise a traceback
    with termination_as_exception():
        try:
            if getattr(args, "backend", None) is None:
                return args.func(args)
            from ipe_gym.backends import use_backend

            with use_backend(args.backend, args.address):
                return args.func(args)
        except (KeyboardInterrupt, Terminated) as exc:
            code, message = interruption_message(exc)
            print(message, file=sys.stderr)
            return code
        except USER_ERRORS as exc:
            message = user_error_message(exc)
            if isinstance(exc, OtherSettings) and hasattr(args, "overwrite"):
                message += ", or pass --overwrite to replace it"  # only a command that has the option
            print(f"ipe-gym: error: {message}", file=sys.stderr)
            return 2


if __name__ == "__main__":
    sys.exit(main())
