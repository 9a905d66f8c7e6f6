"""Compiled kernels and their disk cache, which cannot go stale.

numba's own disk cache checks only the source file of the function it compiled. A kernel that
calls a kernel of another file (the simulator's phases call the IPE models, the effects call the
wall model, ...) has the callee compiled into it, so after an edit of the callee's file it would
keep running the old code. Every kernel of the package is therefore declared with :func:`kernel`
(or :func:`callback`), which puts its cache in a folder named after a hash of the source of every
module of the package that compiles code, and of the versions of Python, numba, llvmlite and MuJoCo.
Any change to any of them selects a new, empty folder, so nothing compiled from other sources is
ever loaded.

The folder is ``$NUMBA_CACHE_DIR/ipe-gym-<hash>`` when ``NUMBA_CACHE_DIR`` is set, else
``$XDG_CACHE_HOME/ipe-gym/numba/<hash>`` (``~/.cache`` when ``XDG_CACHE_HOME`` is unset). Folders
of older sources are left behind; they are safe to delete.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import platform
import re
from pathlib import Path
from typing import Any, Callable, Iterator

import llvmlite
import mujoco
import numba

PACKAGE_ROOT = Path(__file__).resolve().parent


_COMPILED = re.compile(r"\bnumba\b|ipe_gym\.kernels\b")


def kernel_sources() -> list[Path]:
    """The package's modules that compile code (they name numba or this module), in a fixed order.
    Compiled code can only call compiled code, so a kernel's callees are all in these files."""
    return sorted(p for p in PACKAGE_ROOT.rglob("*.py") if _COMPILED.search(p.read_text(encoding="utf-8")))


@functools.lru_cache(maxsize=1)
def source_hash() -> str:
    digest = hashlib.sha256()
    for part in (platform.python_version(), numba.__version__, llvmlite.__version__, mujoco.__version__):
        digest.update(part.encode() + b"\0")
    for path in kernel_sources():
        digest.update(path.relative_to(PACKAGE_ROOT).as_posix().encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def cache_directory() -> Path:
    """Where this installation's compiled kernels are cached (see the module docstring)."""
    user = os.environ.get("NUMBA_CACHE_DIR")
    if user:
        return Path(user) / f"ipe-gym-{source_hash()}"
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "ipe-gym" / "numba" / source_hash()


@contextlib.contextmanager
def _caching_into_our_directory() -> Iterator[None]:
    # numba picks a function's cache folder when caching is enabled, i.e. while it is decorated;
    # the global setting is changed for that moment only, so user code keeps numba's default
    previous = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = str(cache_directory())
    try:
        yield
    finally:
        numba.config.CACHE_DIR = previous


def kernel(function: Callable | None = None, **options: Any):
    """``numba.njit(cache=True, **options)`` with the cache of this module; use as ``@kernel`` or
    ``@kernel(inline="always")``."""

    def decorate(fn: Callable):
        with _caching_into_our_directory():
            return numba.njit(cache=True, **options)(fn)

    return decorate(function) if function is not None else decorate


def callback(signature: Any) -> Callable:
    """``numba.cfunc(signature, cache=True)`` with the cache of this module."""

    def decorate(fn: Callable):
        with _caching_into_our_directory():
            return numba.cfunc(signature, cache=True)(fn)

    return decorate
