"""Compiled kernels and their disk cache, which cannot go stale.

numba's own disk cache checks only the source file of the function it compiled. A kernel that
calls a kernel of another file (the simulator's phases call the IPE models, the effects call the
wall model, ...) has the callee compiled into it, so after an edit of the callee's file it would
keep running the old code. Every kernel of the package is therefore declared with :func:`kernel`
(or :func:`callback`), which puts its cache in a folder named after a hash of the source of every
module of the package that compiles code, and of the versions of Python, numba, llvmlite and MuJoCo.
Any change to any of them selects a new, empty folder, so nothing compiled from other sources is
ever loaded. Components' kernels (IPE models, nuisance effects, a user's too) are compiled as C
functions from the file that defines them and reached by address, never compiled into a caller;
they call nothing compiled elsewhere, so numba's own check of their file keeps them fresh. A
user's kernel is not cached at all (:func:`cached`): it compiles in each process.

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
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import llvmlite
import llvmlite.ir
import mujoco
import numba
import numba.extending
import numpy as np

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
    settings: Any = numba.config  # options read from the environment at import; numba's stubs omit them
    previous = settings.CACHE_DIR
    settings.CACHE_DIR = str(cache_directory())
    try:
        yield
    finally:
        settings.CACHE_DIR = previous


def cached(fn: Callable) -> bool:
    """Whether ``fn``'s compiled form is cached: only the package's own. A cache entry records the
    module name its function was compiled under, and loading it imports that module again: a user's
    script, once run as a module (by runpy, a test, a spawned worker), would run again as that module
    when next run as a script, registering its components twice, or fail to load where the name is
    not importable. A user's kernel is small and compiles in each process instead."""
    return (getattr(fn, "__module__", None) or "").split(".")[0] == __name__.split(".")[0]


def kernel(function: Callable | None = None, **options: Any):
    """``numba.njit(cache=True, **options)`` with the cache of this module (a user's function: not
    cached, :func:`cached`); use as ``@kernel`` or ``@kernel(inline="always")``."""

    def decorate(fn: Callable):
        with _caching_into_our_directory():
            return numba.njit(cache=cached(fn), **options)(fn)

    return decorate(function) if function is not None else decorate


def callback(signature: Any) -> Callable:
    """``numba.cfunc(signature, cache=True)`` with the cache of this module (a user's function: not
    cached, :func:`cached`)."""

    def decorate(fn: Callable):
        with _caching_into_our_directory():
            return numba.cfunc(signature, cache=cached(fn))(fn)

    return decorate


# ---------------------------------------------------------------- calls through function pointers
# Components that users may add (IPE models, ...) reach compiled code as C function pointers: each
# compiles its kernel to a ``cfunc`` of its family's signature, and compiled loops call the address
# stored in their parameters. Only the address varies, so the loops compile and cache once for every
# component, built-in or a user's.
_double_ptr = numba.types.CPointer(numba.types.float64)
# The annotation of a kernel's float64* argument: numba indexes the pointer like a 1-D float64 array
# (no shape, no bounds check).
Float64Pointer = np.ndarray
RATIO_SIGNATURE = numba.types.float64(numba.types.float64, _double_ptr)  # an IPE thrust-ratio model
PAIR_SIGNATURE = numba.types.void(numba.types.float64, _double_ptr, _double_ptr)  # an in-wall model
# a nuisance effect's step: (rotors, state, params, noise, inputs, outputs), see ipe_gym.physics.nuisance
NUISANCE_SIGNATURE = numba.types.void(
    numba.types.int64, _double_ptr, _double_ptr, _double_ptr, _double_ptr, _double_ptr
)


def intrinsic(typer: Callable[..., Any]) -> Callable[..., Any]:
    """``numba.extending.intrinsic``, typed as compiled code calls the result: numba's stubs give it
    the typer's signature, typing context first, which no call site passes."""
    return numba.extending.intrinsic(typer)


def _pointer_call(return_type):
    """An intrinsic ``call(address, *arguments)`` that calls the C function at ``address``: scalar
    arguments (float64, int64) are passed as they are, float64 arrays as their data pointers."""

    def typer(typingctx, address, *arguments):
        sig = return_type(numba.types.int64, *arguments)

        def codegen(context, builder, signature, args):
            values, kinds = [], []
            for value, kind in zip(args[1:], signature.args[1:], strict=True):
                if isinstance(kind, numba.types.Array):
                    values.append(context.make_array(kind)(context, builder, value).data)
                else:
                    values.append(value)
                kinds.append(values[-1].type)
            fnty = llvmlite.ir.FunctionType(context.get_value_type(return_type), kinds)
            result = builder.call(builder.inttoptr(args[0], fnty.as_pointer()), values)
            return context.get_dummy_value() if return_type == numba.types.void else result

        return sig, codegen

    return typer


@intrinsic
def call_ratio(typingctx, address, x, params):
    """``f(x, params)`` for the ``RATIO_SIGNATURE`` cfunc at ``address``; params a float64 array."""
    return _pointer_call(numba.types.float64)(typingctx, address, x, params)


@intrinsic
def call_pair(typingctx, address, x, params, out):
    """``f(x, params, out)`` for the ``PAIR_SIGNATURE`` cfunc at ``address``: writes out[0], out[1]."""
    return _pointer_call(numba.types.void)(typingctx, address, x, params, out)


@intrinsic
def call_nuisance(typingctx, address, rotors, state, params, noise, inputs, outputs):
    """The ``NUISANCE_SIGNATURE`` cfunc at ``address`` on float64 arrays (their data pointers)."""
    return _pointer_call(numba.types.void)(typingctx, address, rotors, state, params, noise, inputs, outputs)
