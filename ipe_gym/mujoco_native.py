"""MuJoCo's C step functions and struct fields, reachable from numba-compiled code.

The simulator's 500 Hz loop (controller, IPE forces, wake, estimator) runs compiled; calling
``mj_step1``/``mj_step2`` from there through ctypes keeps Python out of the loop entirely. This
module finds MuJoCo's shared library (shipped inside the ``mujoco`` wheel), the raw struct
addresses the Python bindings expose as ``_address``, and the byte offsets of the two scalar
fields the loop needs (``mjModel.opt.disableflags``, ``mjData.ncon``) by writing sentinels through
the bindings and finding them in memory. ``native_step_available()`` is False when any of that
fails, and the simulator then drives the same compiled kernels from a Python loop instead.
"""

from __future__ import annotations

import ctypes
import functools
import glob
import os

import mujoco
import numba
import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

_SENTINELS = (0x2A5A5A5, 0x15A5A5A)
_SCAN_BYTES = 1 << 20  # the structs are far smaller than this; the scan stops at the first match


@functools.lru_cache(maxsize=1)
def _library() -> ctypes.CDLL | None:
    folder = os.path.dirname(mujoco.__file__)
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        for path in sorted(glob.glob(os.path.join(folder, pattern))):
            try:
                lib = ctypes.CDLL(path)
            except OSError:
                continue
            for name in ("mj_step1", "mj_step2"):
                fn = getattr(lib, name)
                fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
                fn.restype = None
            return lib
    return None


def _find_int32(address: int, setter, getter) -> int | None:
    """Byte offset of the int32 field that ``setter`` writes, inside the struct at ``address``."""
    original = getter()
    try:
        candidates = None
        for sentinel in _SENTINELS:
            setter(sentinel)
            raw = np.frombuffer(ctypes.string_at(address, _SCAN_BYTES), dtype=np.int32)
            hits = set(np.flatnonzero(raw == sentinel).tolist())
            candidates = hits if candidates is None else candidates & hits
        if candidates is None or len(candidates) != 1:
            return None
        return 4 * candidates.pop()
    finally:
        setter(original)


@functools.lru_cache(maxsize=1)
def struct_offsets() -> tuple[int, int] | None:
    """(offset of opt.disableflags in mjModel, offset of ncon in mjData), or None if not found."""
    spec = mujoco.MjSpec()
    spec.worldbody.add_body().add_geom(size=[0.1, 0, 0])
    model = spec.compile()
    data = mujoco.MjData(model)
    if not hasattr(model, "_address") or not hasattr(data, "_address"):
        return None

    def set_flags(v):
        model.opt.disableflags = v

    def set_ncon(v):
        data.ncon = v

    flags = _find_int32(model._address, set_flags, lambda: model.opt.disableflags)
    ncon = _find_int32(data._address, set_ncon, lambda: data.ncon)
    if flags is None or ncon is None:
        return None
    return flags, ncon


def native_step_available() -> bool:
    return _library() is not None and struct_offsets() is not None


def step_functions():
    """The ctypes ``mj_step1`` and ``mj_step2`` (numba calls ctypes functions in nopython mode)."""
    lib = _library()
    return lib.mj_step1, lib.mj_step2


@intrinsic
def _as_pointer(typingctx, address):
    """An integer address as a typed pointer (what numba.carray takes)."""
    sig = types.voidptr(address)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return sig, codegen


@numba.njit(cache=True)
def float_view(address, n):
    """The n float64 values at ``address`` as an array (no copy)."""
    return numba.carray(_as_pointer(address), (n,), np.float64)


@numba.njit(cache=True)
def int_view(address, n):
    """The n int32 values at ``address`` as an array (no copy)."""
    return numba.carray(_as_pointer(address), (n,), np.int32)
