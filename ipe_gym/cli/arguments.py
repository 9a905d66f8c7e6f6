"""The command line's shared vocabulary: argument types that reject bad values with one line,
the options several subcommands declare alike, and the parser class whose help states every
default and whose errors are one ``ipe-gym: error:`` line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from typing import Any, NoReturn


def zero_or_whole(minimum: int) -> Callable[[str], int]:
    """An argparse type: 0 or a whole number >= ``minimum``."""
    parse_whole = whole(0)

    def parse(text: str) -> int:
        value = parse_whole(text)
        if 0 < value < minimum:
            raise argparse.ArgumentTypeError(f"must be 0 or >= {minimum}, got {value}")
        return value

    parse.__name__ = "whole number"
    return parse


def whole(minimum: int) -> Callable[[str], int]:
    """An argparse type: a whole number >= ``minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        return value

    parse.__name__ = "whole number"
    return parse


def _finite_number(text: str, at_least_zero: bool) -> float:
    """``text`` as a finite number > 0 (>= 0 when ``at_least_zero``), else a one-line error."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    low_ok = value >= 0 if at_least_zero else value > 0
    if not (low_ok and value < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number {'>=' if at_least_zero else '>'} 0, got {text}")
    return value


def positive(text: str) -> float:
    """An argparse type: a finite number > 0."""
    return _finite_number(text, at_least_zero=False)


class SeedListError(argparse.ArgumentTypeError, ValueError):
    """A bad seed list: argparse prints its message as the option's error, and callers that parse
    the text themselves catch it as a ValueError."""


def seed_list(text: str) -> list[int]:
    """An argparse type: seeds as a range ``"a-b"`` (both ends included) or comma-separated
    (``"3,5,8"``), whole numbers >= 0; :class:`SeedListError` (a ValueError) otherwise."""
    try:
        if "-" in text and "," not in text:
            low, high = (int(part) for part in text.split("-"))
            seeds = list(range(low, high + 1))
        else:
            seeds = [int(part) for part in text.split(",")]
    except ValueError:
        seeds = []
    if not seeds or min(seeds) < 0:
        raise SeedListError(f"seeds must be a range a-b or comma-separated whole numbers >= 0, got {text!r}")
    return seeds


def non_negative(text: str) -> float:
    """An argparse type: a finite number >= 0."""
    return _finite_number(text, at_least_zero=True)


def at_most(maximum: float) -> Callable[[str], float]:
    """An argparse type: a finite number in [0, maximum]."""

    def parse(text: str) -> float:
        value = _finite_number(text, at_least_zero=True)
        if value > maximum:
            raise argparse.ArgumentTypeError(f"must be at most {maximum}, got {text}")
        return value

    return parse


COUNT, WORKERS, SEED = whole(1), whole(1), whole(0)


def seed_workers(parser: argparse.ArgumentParser, seed_help: str, workers: bool = True) -> None:
    """``--seed`` (default 0; ``seed_help`` says what it seeds) and, when ``workers``, ``--workers``:
    declared alike by every command that draws seeds or runs in parallel."""
    parser.add_argument("--seed", type=SEED, default=0, help=seed_help)
    if workers:
        parser.add_argument("--workers", type=WORKERS, default=None, help="processes (default: all cores)")


def backend_options(parser: argparse.ArgumentParser) -> None:
    """``--backend`` and ``--address``: where the command's units (trials, episodes, configurations) run."""
    from ipe_gym.backends import BACKENDS

    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        default="local",
        help="local: processes on this machine; ray: a Ray cluster's workers, with byte-identical "
        "results (needs the ray extra; default: local)",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="with --backend ray: the cluster's address, HOST:6379 or auto (default: none, a Ray "
        "instance on this machine for the run)",
    )


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Help in which every option states its default: ``(default: X)`` is added unless the text
    already names it. A default of None or "" stands for something only words say ("all cores",
    "the env's"), so such an option's help says it itself (``envs_tests/test_cli_help.py`` checks
    every option of every subcommand). A flag's default is off; a required option is marked so.
    Descriptions and epilogs keep their line breaks (the benchmark's list of policies)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if not action.option_strings or action.default is argparse.SUPPRESS:
            return text  # a positional argument, -h, --version
        if action.required:
            return f"{text} (required)"
        if "default" in text.lower():
            return text
        if action.nargs == 0:  # store_true, store_false, store_const
            return f"{text} (default: off)"
        if action.default is None or action.default == "" or action.default == []:
            return text
        return f"{text} (default: %(default)s)"


class Parser(argparse.ArgumentParser):
    """Reports a bad argument as every other user mistake: one ``ipe-gym: error:`` line (after the usage).
    Subcommands' parsers are of this class too, so all of them format help with :class:`HelpFormatter`."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        self.print_usage(sys.stderr)
        command = self.prog.removeprefix("ipe-gym").strip()
        self.exit(2, f"ipe-gym: error: {command + ': ' if command else ''}{message}\n")
