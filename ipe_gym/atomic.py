"""Atomic file writes: write to a temporary file beside the target, then rename it into place, so
an interrupted write never leaves a partial file under the target's name."""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path


def naming(exc: OSError, path: str | Path) -> OSError:
    """``exc`` itself, naming ``path`` (the file the user gave) instead of a hidden file beside it."""
    exc.filename = str(path)
    return exc


def refuse_folder(path: str | Path) -> None:
    """IsADirectoryError naming ``path`` if a folder is where a file is to be written."""
    if Path(path).is_dir():
        raise IsADirectoryError(errno.EISDIR, "a folder is there, where a file is to be written", str(path))


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path to write; on success it replaces ``path``, on failure it is removed."""
    path = Path(path)
    refuse_folder(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:  # name the target, not the temporary file beside it
        raise naming(exc, path) from None
    os.close(fd)
    try:
        yield Path(tmp)
        # mkstemp makes the file private (0600); give it the permissions a plain open() would
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def check_writable(path: str | Path) -> None:
    """Make ``path``'s folder if missing and check that a file can be created in it, before a long
    run that would write ``path`` only at its end; the OS's error names ``path``."""
    path = Path(path)
    refuse_folder(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with tempfile.TemporaryFile(dir=path.parent):
            pass
    except OSError as exc:
        raise naming(exc, path) from None


def write_bytes(path: str | Path, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
