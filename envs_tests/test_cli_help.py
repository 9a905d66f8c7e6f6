"""Every option of every ``ipe-gym`` subcommand, nested ones included, has help that states its default.

The walk covers whatever subcommands build_parser() has, so a new one is checked as soon as it exists.
"""

from __future__ import annotations

import argparse

import pytest

from ipe_gym.cli import build_parser, main


def _parsers(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    """(command path, parser) of ``parser`` and of every subcommand below it, depth first."""
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {choice.dest: choice.help for choice in action._choices_actions}
            for name, child in action.choices.items():
                assert helps.get(name), f"subcommand {' '.join((*path, name))!r} has no help line"
                yield from _parsers(child, (*path, name))


def _shown_defaults(default) -> list[str]:
    """The spellings of a value default of which one must appear in the help."""
    if isinstance(default, float):
        return [str(default), f"{default:g}"]
    return [str(default)]


def _problems(path: tuple[str, ...], parser: argparse.ArgumentParser) -> list[str]:
    formatter = parser._get_formatter()
    problems = []
    command = " ".join(("ipe-gym", *path))
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._VersionAction, argparse._SubParsersAction)):
            continue
        name = "/".join(action.option_strings) or action.dest
        if not action.help or action.help is argparse.SUPPRESS:
            problems.append(f"{command} {name}: no help")
            continue
        text = formatter._expand_help(action)  # what --help prints for it, before line wrapping
        if not action.option_strings:  # a positional argument has no default
            continue
        if action.required:
            if "required" not in text:
                problems.append(f"{command} {name}: required but its help does not say so: {text!r}")
            continue
        if "default" not in text.lower():
            problems.append(f"{command} {name}: help does not state the default ({action.default!r}): {text!r}")
        elif (
            isinstance(action.default, (int, float, str))
            and not isinstance(action.default, bool)
            and action.default != ""
            and not any(s in text for s in _shown_defaults(action.default))
        ):
            problems.append(f"{command} {name}: the default {action.default!r} is not the one shown: {text!r}")
    return problems


def test_walk_reaches_every_subcommand_including_nested_ones():
    paths = {path for path, _ in _parsers(build_parser())}
    # the commands this test was written against; ones added later are walked too
    assert {("demo",), ("collect",), ("models",), ("benchmark",), ("plot",), ("plot", "dataset")} <= paths


def test_every_option_of_every_subcommand_describes_itself_and_its_default():
    problems = [problem for path, parser in _parsers(build_parser()) for problem in _problems(path, parser)]
    assert not problems, "\n".join(problems)


def test_the_check_catches_an_option_without_help_or_with_a_stale_default():
    parser = argparse.ArgumentParser(formatter_class=build_parser().formatter_class)
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--workers", type=int, default=None, help="processes")
    parser.add_argument("--epochs", type=int, default=30, help="epochs (default: 20)")
    parser.add_argument("--networks", type=int, default=50, help="networks")
    parser.add_argument("--out", required=True, help="folder")
    problems = _problems(("x",), parser)
    assert [p.split(":")[0] for p in problems] == ["ipe-gym x --trials", "ipe-gym x --workers", "ipe-gym x --epochs"]


def test_models_help_lists_each_option_with_a_description(capsys):
    with pytest.raises(SystemExit):
        main(["models", "--help"])
    out = capsys.readouterr().out
    assert "training epochs per DNN (default: 30)" in " ".join(out.split())
    assert "--out OUT models folder to write" in " ".join(out.split())


def test_benchmark_help_keeps_the_policy_listing_and_names_the_video_format(capsys):
    with pytest.raises(SystemExit):
        main(["benchmark", "--help"])
    out = capsys.readouterr().out
    # the epilog is raw: one policy per line, as the registry lists them
    assert "\n  pf-oracle " in out and "\n  none " in out
    joined = " ".join(out.split())
    assert "episode.mp4 when imageio-ffmpeg is installed" in joined and "else episode.gif" in joined
    assert "(default: no video)" in joined


def test_every_example_script_answers_help_and_writes_nothing(tmp_path):
    """``python examples/X.py --help`` prints a usage and exits 0 without running the example (once
    several ran and wrote outputs, one a file named '--help.png'). Run in a scratch folder, all at
    once: the folder stays empty. A plugin file (extend_policy.py) is not a script and is skipped."""
    import subprocess
    import sys
    from pathlib import Path

    scripts = sorted((Path(__file__).resolve().parents[1] / "examples").glob("*.py"))
    scripts = [script for script in scripts if script.name != "extend_policy.py"]
    runs = {
        script.name: subprocess.Popen(
            [sys.executable, str(script), "--help"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE
        )
        for script in scripts
    }
    for name, run in runs.items():
        out, err = run.communicate(timeout=300)
        assert run.returncode == 0 and out.decode().startswith("usage:"), (name, err.decode()[-500:])
    assert len(runs) >= 17 and not any(tmp_path.iterdir())
