"""The simulator's compiled ``mjcb_control`` (see :mod:`ipe_gym.mujoco_native`).

Imported only when the native step is available, so that ``IPE_GYM_NATIVE=0`` or a MuJoCo
library without ``mj_getState`` never builds it. Compiled on first use, then cached on disk.
"""

from __future__ import annotations

import numpy as np
from numba import types

from ipe_gym.kernels import callback
from ipe_gym.mujoco_native import USERDATA_MARKER, USERDATA_SIZE, get_userdata, register_symbols
from ipe_gym.sim_phases import control_substep

if not register_symbols():  # pragma: no cover - guarded by native_step_available()
    raise ImportError("MuJoCo's mj_getState is not reachable from compiled code")


@callback(types.void(types.voidptr, types.voidptr))
def control_callback(model, data):
    """Phase B of the previous substep and phase A of this one, for data stepped by a simulator."""
    userdata = np.zeros(USERDATA_SIZE)
    get_userdata(model, data, userdata.ctypes.data)
    if userdata[0] != USERDATA_MARKER:  # not a vehicle of ours
        return
    control_substep(np.int64(userdata[1]), np.int64(userdata[2]))
