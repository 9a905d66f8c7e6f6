"""A module of the package as it was at another git revision, for benchmarks that time this tree's
code against it in one process (``--against REV``)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path
from types import ModuleType


def module_at(revision: str, path: str, folder: Path) -> ModuleType:
    """The file ``path`` (e.g. ``ipe_gym/learning/fused.py``) at git revision ``revision``, written
    into ``folder`` and imported under a name of its own. It imports the rest of the package from
    this tree, so it must not need what changed elsewhere since."""
    source = subprocess.run(["git", "show", f"{revision}:{path}"], capture_output=True, text=True, check=False)
    if source.returncode != 0:
        sys.exit(f"--against {revision}: {source.stderr.strip()}")
    file = folder / f"{Path(path).stem}_{revision}.py"
    file.write_text(source.stdout, encoding="utf-8")
    spec = importlib.util.spec_from_file_location(file.stem, file)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
