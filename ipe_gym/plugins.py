"""Plugins of the ``ipe-gym`` command: user files run before a command, whose registrations last
for that command only.

``ipe-gym --plugin FILE COMMAND ...`` runs each FILE (``runpy.run_path``) before the command, so a
component it registers, e.g. a policy, is there for the command, its choices and its help.
"""

from __future__ import annotations

import argparse
import contextlib
import runpy
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import NoReturn

from ipe_gym.runs import first_line


class _NoPlugins(Exception):
    pass


class _PluginParser(argparse.ArgumentParser):
    """Finds the top-level ``--plugin`` options; a mistake in them is left to the full parser."""

    def error(self, message: str) -> NoReturn:
        raise _NoPlugins(message)


def plugin_paths(argv: Sequence[str]) -> list[str]:
    """The paths of the top-level ``--plugin`` options of a command line (none if they are malformed:
    the full parser then reports the mistake)."""
    parser = _PluginParser(add_help=False)
    parser.add_argument("--plugin", action="append", default=[])
    parser.add_argument("rest", nargs=argparse.REMAINDER)  # from the command on: its own options
    try:
        return parser.parse_known_args(argv)[0].plugin
    except _NoPlugins:
        return []


@contextlib.contextmanager
def plugins(paths: Sequence[str]) -> Iterator[None]:
    """Run each plugin file; on leaving, what they registered is gone and what they replaced is back.

    A missing file or an exception in one is a ValueError naming the file (one line)."""
    import ipe_gym.avoidance.policies  # noqa: F401  (the built-in policies, before the snapshot)
    from ipe_gym.components import KINDS, REGISTRY

    before = {kind: dict(REGISTRY.items(kind)) for kind in KINDS}
    # one file named twice (however spelled) runs once: a second run would register its names again
    unique: dict[Path, str] = {}
    for path in paths:
        unique.setdefault(Path(path).resolve(), path)
    try:
        for path in unique.values():
            if not Path(path).is_file():
                raise ValueError(f"plugin {path} does not exist")
            try:
                runpy.run_path(str(path))
            except Exception as exc:  # noqa: BLE001  (whatever the user's file raises: one line, no traceback)
                detail = f": {first_line(exc)}" if str(exc).strip() else ""
                raise ValueError(f"plugin {path} failed: {type(exc).__name__}{detail}") from None
        yield
    finally:
        for kind, known in before.items():
            for name, component in REGISTRY.items(kind):
                if name not in known:
                    # ipe_gym's own components may first be imported by a plugin: they stay
                    if not component.__module__.startswith("ipe_gym."):
                        REGISTRY.unregister(kind, name)
                elif component is not known[name]:  # a plugin swapped one (replace=True)
                    REGISTRY.register(known[name], replace=True)
            for name, component in known.items():
                if name not in REGISTRY.names(kind):  # a plugin removed one
                    REGISTRY.register(component)
