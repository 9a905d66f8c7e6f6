"""``ipe-gym --version`` and CHANGELOG.md agree with the version pyproject.toml builds."""

import importlib.metadata
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from ipe_gym.cli import main

ROOT = Path(__file__).resolve().parents[1]


def pyproject_version() -> str:
    # the [project] table's own version line (tomllib is 3.11+, the package supports 3.10)
    match = re.search(
        r'^\[project\]$.*?^version = "([^"]+)"$', (ROOT / "pyproject.toml").read_text(), re.MULTILINE | re.DOTALL
    )
    assert match, "pyproject.toml has no [project] version"
    return match.group(1)


def test_version_prints_the_installed_metadata(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    installed = importlib.metadata.version("ipe-gym")
    assert capsys.readouterr().out == f"ipe-gym {installed}\n"
    # an install older than the tree would print a stale number: reinstall after a version bump
    assert installed == pyproject_version()


def test_console_script_prints_the_version():
    script = shutil.which("ipe-gym", path=str(Path(sys.executable).parent))
    assert script is not None, "the ipe-gym console script is not installed beside this Python"
    done = subprocess.run([script, "--version"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout == f"ipe-gym {pyproject_version()}\n"


def test_changelog_has_unreleased_and_the_current_version():
    text = (ROOT / "CHANGELOG.md").read_text()
    headings = re.findall(r"^## \[([^\]]+)\](?: - (\d{4}-\d{2}-\d{2}))?$", text, re.MULTILINE)
    names = [name for name, _ in headings]
    assert names[0] == "Unreleased", "the first section is [Unreleased], where changes are collected"
    assert pyproject_version() in names, f"CHANGELOG.md has no section for version {pyproject_version()}"
    released = [(name, date) for name, date in headings[1:]]
    assert all(date for _, date in released), "every released version has a date"
    versions = [tuple(int(p) for p in name.split(".")) for name, _ in released]
    assert versions == sorted(versions, reverse=True), "versions are listed newest first"
