"""The compiled control step's way into MuJoCo, through documented interfaces only.

The simulator's 500 Hz loop (controller, IPE forces, wake, estimator) runs compiled. MuJoCo calls
it back: :func:`control_callback_installed` installs a numba ``cfunc`` as ``mjcb_control`` with
``mujoco.set_mjcb_control`` (the bindings take a ctypes function pointer and do not take the GIL
per call), and the simulator steps each vehicle with ``mujoco.mj_step(model, data, nstep)``. So
MuJoCo runs entirely inside its own bindings: an engine error raises ``mujoco.FatalError`` as
everywhere else, instead of reaching the default handler that ends the process.

The callback finds its work through ``mjData.userdata``, which it reads with the C API function
``mj_getState(m, d, dest, mjSTATE_USERDATA)``: a marker, the address of the simulator's context
(an int64 array) and the vehicle index. Data of other models carry no marker and are left alone,
so the callback is harmless if another model steps while it is installed. No struct offsets are
guessed: contacts come from a contact sensor, ray substeps from the rangefinders' ``interval``.

``mj_getState`` reaches compiled code as an external symbol registered with llvmlite (the way
numba links its own runtime), so the compiled callback can be cached on disk like every kernel.
``native_step_available()`` is False when MuJoCo's library or that symbol cannot be found, or
when ``IPE_GYM_NATIVE=0``; the simulator then runs the same kernels from a Python loop around
``mj_step1``/``mj_step2``, with identical numbers.

MuJoCo's Python bindings install a profiling timer as ``mjcb_time`` when the first ``MjData`` is
made; MuJoCo then reads the clock at the start and end of every stage of every substep, for
``mjData.timer``. That was 20-30 us of a 25-substep control step (5-10 % of the env's step).
``profiling_timer`` (a :class:`ProfilingTimerPause`) sets that process-wide pointer to NULL while
the simulator steps (the C API's documented way to disable a callback) and puts back whatever it
found afterwards, so other code's timers are untouched; ``IPE_GYM_MUJOCO_TIMERS=1`` keeps them on,
for profiling MuJoCo's stages inside ipe-gym.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import glob
import os
import threading
from collections.abc import Iterator

import mujoco
import numba
import numpy as np
from llvmlite import binding as llvm
from llvmlite import ir
from numba import types
from numba.core import cgutils

from ipe_gym.kernels import intrinsic, kernel

NATIVE_ENV_VAR = "IPE_GYM_NATIVE"  # "0" forces the Python loop (tests compare the two)
TIMERS_ENV_VAR = "IPE_GYM_MUJOCO_TIMERS"  # "1" keeps MuJoCo's profiling timer on while ipe-gym steps
USERDATA_MARKER = 7.0216e11  # userdata[0] of data stepped by an ipe-gym simulator (any unlikely float)
USERDATA_SIZE = 3  # marker, context address, vehicle index
_USERDATA_SPEC = int(mujoco.mjtState.mjSTATE_USERDATA)
_GET_STATE_SYMBOL = "mj_getState"


def native_disabled() -> bool:
    return os.environ.get(NATIVE_ENV_VAR, "1") == "0"


@functools.lru_cache(maxsize=1)
def _library() -> ctypes.CDLL | None:
    """MuJoCo's shared library as shipped in the ``mujoco`` wheel (already loaded by the bindings)."""
    folder = os.path.dirname(mujoco.__file__)
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        for path in sorted(glob.glob(os.path.join(folder, pattern))):
            try:
                return ctypes.CDLL(path)
            except OSError:
                continue
    return None


@functools.lru_cache(maxsize=1)
def register_symbols() -> bool:
    """Make ``mj_getState`` resolvable by compiled code; False if the library lacks it."""
    lib = _library()
    if lib is None or not hasattr(lib, _GET_STATE_SYMBOL):
        return False
    llvm.add_symbol(_GET_STATE_SYMBOL, ctypes.cast(getattr(lib, _GET_STATE_SYMBOL), ctypes.c_void_p).value)
    return True


def native_step_available() -> bool:
    """Whether compiled code can read ``mjData.userdata`` (see the module docstring); False with
    ``IPE_GYM_NATIVE=0``, checked first so that nothing native is touched then."""
    return not native_disabled() and register_symbols()


@intrinsic
def _as_pointer(typingctx, address):
    """An integer address as a typed pointer (what numba.carray takes)."""
    sig = types.voidptr(address)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return sig, codegen


@intrinsic
def get_userdata(typingctx, model, data, destination):
    """``mj_getState(model, data, destination, mjSTATE_USERDATA)``: copy ``data.userdata`` out."""
    sig = types.void(types.voidptr, types.voidptr, types.voidptr)

    def codegen(context, builder, signature, args):
        int32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [cgutils.voidptr_t, cgutils.voidptr_t, cgutils.voidptr_t, int32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, _GET_STATE_SYMBOL)
        builder.call(fn, [args[0], args[1], args[2], ir.Constant(int32, _USERDATA_SPEC)])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def store_value(typingctx, address, value):
    """Write a compiled value (e.g. a tuple of array views) to the memory at ``address``."""
    sig = types.void(types.int64, value)

    def codegen(context, builder, signature, args):
        pointer = builder.inttoptr(args[0], context.get_value_type(signature.args[1]).as_pointer())
        builder.store(args[1], pointer)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def load_value(typingctx, address, typeref):
    """Read back a value of numba type ``typeref`` stored by :func:`store_value`. Only for values
    whose arrays view foreign memory (no NumPy owner), so no reference counts are at stake."""
    value_type = typeref.instance_type
    sig = value_type(types.int64, typeref)

    def codegen(context, builder, signature, args):
        pointer = builder.inttoptr(args[0], context.get_value_type(value_type).as_pointer())
        value = builder.load(pointer)
        context.nrt.incref(builder, value_type, value)
        return value

    return sig, codegen


@intrinsic
def size_of(typingctx, typeref):
    """Bytes :func:`store_value` writes for a value of numba type ``typeref``."""
    value_type = typeref.instance_type
    sig = types.int64(typeref)

    def codegen(context, builder, signature, args):
        return context.get_constant(types.int64, context.get_abi_sizeof(context.get_value_type(value_type)))

    return sig, codegen


@kernel
def float_view(address, n):
    """The n float64 values at ``address`` as an array (no copy)."""
    return numba.carray(_as_pointer(address), (n,), np.float64)


@kernel
def int_view(address, n):
    """The n int64 values at ``address`` as an array (no copy)."""
    return numba.carray(_as_pointer(address), (n,), np.int64)


_callback_lock = threading.Lock()
_callback_users = 0
_displaced = None  # the callback that was installed before ours, while ours stands in for it


@contextlib.contextmanager
def control_callback_installed(callback) -> Iterator[None]:
    """Have ``callback`` (a numba ``cfunc``) installed as ``mjcb_control`` during the block.

    The callback is process-wide in MuJoCo. Ours ignores data of other models, so once installed
    it stays (checking costs 0.05 us; setting it, a few): only when someone else's callback is
    installed is it displaced for the duration of the block and put back afterwards."""
    global _callback_users, _displaced
    ours = callback.ctypes
    with _callback_lock:
        current = mujoco.get_mjcb_control()
        if current is not ours:
            if _callback_users == 0:
                _displaced = current
            mujoco.set_mjcb_control(ours)
        _callback_users += 1
    try:
        yield
    finally:
        with _callback_lock:
            _callback_users -= 1
            if _callback_users == 0 and _displaced is not None:
                mujoco.set_mjcb_control(_displaced)
                _displaced = None


def keep_mujoco_timers() -> bool:
    """Whether ``IPE_GYM_MUJOCO_TIMERS=1`` asks simulators made from now on to leave MuJoCo's
    profiling timer on (``mjData.timer`` then fills, at 20-30 us per control step)."""
    return os.environ.get(TIMERS_ENV_VAR, "0") == "1"


class ProfilingTimerPause:
    """MuJoCo's profiling timer (the global ``mjcb_time``) off between :meth:`pause` and
    :meth:`resume`; nested and concurrent pauses (``mj_step`` releases the GIL) restore the pointer
    the first one found when the last one ends. A no-op when the pointer cannot be reached or with
    ``IPE_GYM_NATIVE=0`` (nothing native is touched then); a simulator made with
    ``IPE_GYM_MUJOCO_TIMERS=1`` does not call it (:func:`keep_mujoco_timers`). A timer that another
    thread installs during a pause is replaced by the saved one when the pause ends."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._users = 0
        self._saved: int | None = None
        self._slot: ctypes.c_void_p | None = None
        self._looked_up = False

    def slot(self) -> ctypes.c_void_p | None:
        """The ``mjcb_time`` pointer in MuJoCo's library, or None (see the class docstring)."""
        with self._lock:
            if not self._looked_up:  # found before it is marked found: a pause never sees a half lookup
                lib = None if native_disabled() else _library()
                try:
                    self._slot = None if lib is None else ctypes.c_void_p.in_dll(lib, "mjcb_time")
                except ValueError:  # a library without the symbol
                    self._slot = None
                self._looked_up = True
        return self._slot

    def pause(self) -> None:
        slot = self._slot if self._looked_up else self.slot()
        if slot is None:
            return
        with self._lock:
            if self._users == 0:
                self._saved = slot.value
                slot.value = None
            self._users += 1

    def resume(self) -> None:
        slot = self._slot
        if slot is None:
            return
        with self._lock:
            if self._users == 0:  # not paused (a resume without its pause)
                return
            self._users -= 1
            if self._users == 0:
                slot.value = self._saved
                self._saved = None


profiling_timer = ProfilingTimerPause()  # the simulator's steps pause it (see the module docstring)
