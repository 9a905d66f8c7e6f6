"""The simulator's compiled state, laid out in flat buffers, and the context through which compiled
code finds it (see :mod:`ipe_gym.sim`).

Every State and Params field is a view of one of four flat buffers. :func:`state_views` and
:func:`params_views` are the one layout, for the Python side (allocation) and the compiled side
alike. A simulator's context (the ``CTX_*`` entries of an int64 array) holds the buffers' addresses
and sizes. MuJoCo's control callback gets only that address, through ``mjData.userdata``.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from ipe_gym.kernels import kernel
from ipe_gym.mujoco_native import float_view, int_view, size_of, store_value
from ipe_gym.physics.nuisance import N_INPUTS, N_OUTPUTS, at

# columns of the per-vehicle address table (addresses of MjData arrays, through their NumPy views)
A_QPOS, A_QVEL, A_QACC, A_CTRL, A_ACT, A_XFRC, A_XMAT, A_RAYS, A_CONTACT, A_COLUMNS = range(10)
# entries of the float parameter vector ``scalars`` (each a physical quantity; the simulator fills
# it by these names, see FlightSimulator._scalars) and of the integer vector ``settings``
(
    P_RATE_LIMIT,
    P_DT,
    P_MAX_THRUST,
    P_EXPONENT,
    P_GYRO_NOISE,
    P_ACC_NOISE,
    P_MOCAP_POS_NOISE,
    P_MOCAP_ATT_NOISE,
    P_EKF_DT,
    P_MEAS_VAR,
    P_OBS_KP,
    P_OBS_KV,
) = range(12)
N_SCALARS = 12
S_LATENCY, S_MOTOR_MODE, S_N_VALUES = range(3)  # substeps of motion-capture delay; 1 = motors action; ray values
N_SETTINGS = 3
# entries of each vehicle's integer counters
C_STEP, C_GYRO_COUNT, C_RING = range(3)
# columns of the simulator's per-vehicle readout (FlightSimulator.readout), refreshed by every step
# and reset: true position (3, m), velocity (3, m/s, world), ZYX attitude (3, rad), 1 if the MuJoCo
# state is finite, 1 if the centre of mass is outside the scene's arena
R_POSITION, R_VELOCITY, R_ATTITUDE, R_FINITE, R_OUTSIDE, R_COLUMNS = 0, 3, 6, 9, 10, 11
# entries of the context array through which the compiled callback finds a simulator
(
    CTX_SUBSTEP,
    CTX_N,
    CTX_SLOTS,
    CTX_SUBSTEPS,
    CTX_STATE_F,
    CTX_STATE_F_LEN,
    CTX_STATE_I,
    CTX_STATE_I_LEN,
    CTX_PARAMS_F,
    CTX_PARAMS_F_LEN,
    CTX_PARAMS_I,
    CTX_PARAMS_I_LEN,
    CTX_N_GEOMETRY,
    CTX_N_GROUND,
    CTX_N_CEILING,
    CTX_N_WALL,
    CTX_ADDRESSES,
    CTX_NOISE,
    CTX_NOISE_COLUMNS,
    CTX_IPE_GROUND,
    CTX_IPE_CEILING,
    CTX_IPE_WALL,
    CTX_VIEWS,
    CTX_STEPPING,
    CTX_ROTORS,
    CTX_N_EFFECTS,
    CTX_N_NUISANCE_STATE,
    CTX_N_NUISANCE_PARAMS,
    CTX_LEN,
) = range(29)


class State(NamedTuple):
    """Per-vehicle state the compiled phases read and write in place (first axis: vehicle)."""

    attitude_sp: np.ndarray  # (n, 3) rad
    thrust_sp: np.ndarray  # (n,) N
    estimated_euler: np.ndarray  # (n, 3) rad, EKF
    measured_euler: np.ndarray  # (n, 3) rad, last delivered motion capture
    rate_integral: np.ndarray  # (n, 3)
    gyro: np.ndarray  # (n, 3) rad/s, last reading
    gyro_sum: np.ndarray  # (n, 3) since the last EKF step
    acc: np.ndarray  # (n, 3) m/s^2, last accelerometer reading
    gyro_bias: np.ndarray  # (n, 3)
    acc_bias: np.ndarray  # (n, 3)
    command: np.ndarray  # (n, rotors) u in [0, 1]
    fraction: np.ndarray  # (n, rotors) commanded T / T_max before the IPE factor
    thrust_ratio: np.ndarray  # (n, rotors)
    wall_wrench: np.ndarray  # (n, rotors, 6)
    intensity: np.ndarray  # (n, rotors, 3) how strongly each rotor feels the ground, ceiling, wall
    distance: np.ndarray  # (n, 3) d_ground, d_ceiling, d_wall
    ekf_quat: np.ndarray  # (n, 4)
    ekf_bias: np.ndarray  # (n, 3)
    ekf_cov: np.ndarray  # (n, 6, 6)
    observer_position: np.ndarray  # (n, 3)
    observer_velocity: np.ndarray  # (n, 3)
    rotation: np.ndarray  # (n, 9) body-to-world rotation of the current substep, saved by phase A for phase B
    nuisance_state: np.ndarray  # (n, nuisance state) the nuisance effects' memory, effect after effect
    nuisance_inputs: np.ndarray  # (n, at(N_INPUTS, rotors)) what the effects read (ipe_gym.physics.nuisance)
    nuisance_outputs: np.ndarray  # (n, at(N_OUTPUTS, rotors)) what they did in the last substep
    pending_pose: np.ndarray  # (n, slots, 7) position and quaternion of motion-capture samples in flight
    pending_deliver: np.ndarray  # (n, slots) int64: step at which a sample arrives, -1 free
    counters: np.ndarray  # (n, 3) int64: step, gyro samples since the EKF step, ring write slot
    collided: np.ndarray  # (n,) int64: 1 if any contact during the control step
    scratch: np.ndarray  # (n, 3 + 2 * rotors) working space of phase A (no allocation per substep)


class Params(NamedTuple):
    scalars: np.ndarray  # (N_SCALARS,) float64, the P_* entries
    gains: np.ndarray  # (5, 3) attitude/rate gains and inertia
    inverse_t: np.ndarray  # (4, rotors) mixer: [T, tau_x, tau_y, tau_z] -> rotor thrusts
    geometry: np.ndarray  # effects kernel geometry
    ground: np.ndarray
    ceiling: np.ndarray
    wall: np.ndarray
    ekf_process: np.ndarray  # (6,)
    gravity: np.ndarray  # (3,)
    ray_ticks: np.ndarray  # (substeps,) int64 0/1: the substeps that end a ray tick
    ekf_ticks: np.ndarray
    mocap_ticks: np.ndarray
    ekf_index: np.ndarray  # (substeps,) int64: which EKF step of the control step ends at substep j
    mocap_index: np.ndarray
    noise_offsets: np.ndarray  # (4,) int64: where the gyro, nuisance, accelerometer, mocap draws start
    settings: np.ndarray  # (N_SETTINGS,) int64, the S_* entries
    nuisance: np.ndarray  # (nuisance params,) the effects' parameters, effect after effect
    nuisance_kernels: np.ndarray  # (effects,) int64: each effect's kernel address
    nuisance_state_start: np.ndarray  # (effects + 1,) int64: each effect's slice of nuisance_state
    nuisance_param_start: np.ndarray  # (effects + 1,) int64: each effect's slice of nuisance
    nuisance_noise_start: np.ndarray  # (effects,) int64: where its draws of substep 0 start
    nuisance_noise_count: np.ndarray  # (effects,) int64: its draws per substep


@kernel
def state_sizes(n, slots, rotors, n_nuisance):
    """Lengths of the float and the integer buffer of a State (the layout of :func:`state_views`)."""
    return (
        n
        * (
            3
            + 1
            + 3 * 8
            + rotors * 6
            + rotors * 6
            + 3
            + 4
            + 3
            + 36
            + 3
            + 3
            + 9
            + n_nuisance
            + at(N_INPUTS, rotors)
            + at(N_OUTPUTS, rotors)
            + 3
            + 2 * rotors
        )
        + n * slots * 7,
        n * slots + n * 3 + n,
    )


@kernel
def state_views(f, k, n, slots, rotors, n_nuisance):
    """The State of n vehicles over a float buffer f and an integer buffer k (no copies)."""
    o = 0
    # one line per field, so the layout reads as a table
    # fmt: off
    attitude_sp = f[o:o + 3 * n].reshape((n, 3)); o += 3 * n  # noqa: E702
    thrust_sp = f[o:o + n]; o += n  # noqa: E702
    estimated_euler = f[o:o + 3 * n].reshape((n, 3)); o += 3 * n  # noqa: E702
    measured_euler = f[o:o + 3 * n].reshape((n, 3)); o += 3 * n  # noqa: E702
    rate_integral = f[o:o + 3 * n].reshape((n, 3)); o += 3 * n  # noqa: E702
    gyro = f[o:o + 3 * n].reshape((n, 3)); o += 3 * n  # noqa: E702
    gyro_sum = f[o:o + 3 * n].reshape((n, 3)); o += 3 * n  # noqa: E702
    acc = f[o:o + 3 * n].reshape((n, 3)); o += 3 * n  # noqa: E702
    gyro_bias = f[o:o + 3 * n].reshape((n, 3)); o += 3 * n  # noqa: E702
    acc_bias = f[o:o + 3 * n].reshape((n, 3)); o += 3 * n  # noqa: E702
    r = rotors
    command = f[o:o + r * n].reshape((n, r)); o += r * n  # noqa: E702
    fraction = f[o:o + r * n].reshape((n, r)); o += r * n  # noqa: E702
    thrust_ratio = f[o:o + r * n].reshape((n, r)); o += r * n  # noqa: E702
    wall_wrench = f[o:o + 6 * r * n].reshape((n, r, 6)); o += 6 * r * n  # noqa: E702
    intensity = f[o:o + 3 * r * n].reshape((n, r, 3)); o += 3 * r * n  # noqa: E702
    distance = f[o:o + 3 * n].reshape((n, 3)); o += 3 * n  # noqa: E702
    ekf_quat = f[o:o + 4 * n].reshape((n, 4)); o += 4 * n  # noqa: E702
    ekf_bias = f[o:o + 3 * n].reshape((n, 3)); o += 3 * n  # noqa: E702
    ekf_cov = f[o:o + 36 * n].reshape((n, 6, 6)); o += 36 * n  # noqa: E702
    observer_position = f[o:o + 3 * n].reshape((n, 3)); o += 3 * n  # noqa: E702
    observer_velocity = f[o:o + 3 * n].reshape((n, 3)); o += 3 * n  # noqa: E702
    rotation = f[o:o + 9 * n].reshape((n, 9)); o += 9 * n  # noqa: E702
    nuisance_state = f[o:o + n_nuisance * n].reshape((n, n_nuisance)); o += n_nuisance * n  # noqa: E702
    n_in, n_out = at(N_INPUTS, r), at(N_OUTPUTS, r)
    nuisance_inputs = f[o:o + n_in * n].reshape((n, n_in)); o += n_in * n  # noqa: E702
    nuisance_outputs = f[o:o + n_out * n].reshape((n, n_out)); o += n_out * n  # noqa: E702
    pending_pose = f[o:o + 7 * n * slots].reshape((n, slots, 7)); o += 7 * n * slots  # noqa: E702
    scratch = f[o:o + (3 + 2 * r) * n].reshape((n, 3 + 2 * r)); o += (3 + 2 * r) * n  # noqa: E702
    q = 0
    pending_deliver = k[q:q + n * slots].reshape((n, slots)); q += n * slots  # noqa: E702
    counters = k[q:q + 3 * n].reshape((n, 3)); q += 3 * n  # noqa: E702
    collided = k[q:q + n]; q += n  # noqa: E702
    # fmt: on
    if o != f.shape[0] or q != k.shape[0]:
        raise ValueError("state buffers do not match the State layout")
    return State(
        attitude_sp,
        thrust_sp,
        estimated_euler,
        measured_euler,
        rate_integral,
        gyro,
        gyro_sum,
        acc,
        gyro_bias,
        acc_bias,
        command,
        fraction,
        thrust_ratio,
        wall_wrench,
        intensity,
        distance,
        ekf_quat,
        ekf_bias,
        ekf_cov,
        observer_position,
        observer_velocity,
        rotation,
        nuisance_state,
        nuisance_inputs,
        nuisance_outputs,
        pending_pose,
        pending_deliver,
        counters,
        collided,
        scratch,
    )


@kernel
def params_sizes(substeps, n_geometry, n_ground, n_ceiling, n_wall, rotors, n_effects, n_nuisance):
    """Lengths of the float and the integer buffer of a Params (the layout of :func:`params_views`)."""
    return (
        N_SCALARS + 15 + 4 * rotors + n_geometry + n_ground + n_ceiling + n_wall + 6 + 3 + n_nuisance,
        5 * substeps + 4 + N_SETTINGS + 5 * n_effects + 2,
    )


@kernel
def params_views(f, k, substeps, n_geometry, n_ground, n_ceiling, n_wall, rotors, n_effects, n_nuisance):
    """The Params over a float buffer f and an integer buffer k (no copies)."""
    o = 0
    # one line per field, so the layout reads as a table
    # fmt: off
    scalars = f[o:o + N_SCALARS]; o += N_SCALARS  # noqa: E702
    gains = f[o:o + 15].reshape((5, 3)); o += 15  # noqa: E702
    inverse_t = f[o:o + 4 * rotors].reshape((4, rotors)); o += 4 * rotors  # noqa: E702
    geometry = f[o:o + n_geometry]; o += n_geometry  # noqa: E702
    ground = f[o:o + n_ground]; o += n_ground  # noqa: E702
    ceiling = f[o:o + n_ceiling]; o += n_ceiling  # noqa: E702
    wall = f[o:o + n_wall]; o += n_wall  # noqa: E702
    ekf_process = f[o:o + 6]; o += 6  # noqa: E702
    gravity = f[o:o + 3]; o += 3  # noqa: E702
    nuisance = f[o:o + n_nuisance]; o += n_nuisance  # noqa: E702
    q = 0
    ray_ticks = k[q:q + substeps]; q += substeps  # noqa: E702
    ekf_ticks = k[q:q + substeps]; q += substeps  # noqa: E702
    mocap_ticks = k[q:q + substeps]; q += substeps  # noqa: E702
    ekf_index = k[q:q + substeps]; q += substeps  # noqa: E702
    mocap_index = k[q:q + substeps]; q += substeps  # noqa: E702
    noise_offsets = k[q:q + 4]; q += 4  # noqa: E702
    settings = k[q:q + N_SETTINGS]; q += N_SETTINGS  # noqa: E702
    e = n_effects
    nuisance_kernels = k[q:q + e]; q += e  # noqa: E702
    nuisance_state_start = k[q:q + e + 1]; q += e + 1  # noqa: E702
    nuisance_param_start = k[q:q + e + 1]; q += e + 1  # noqa: E702
    nuisance_noise_start = k[q:q + e]; q += e  # noqa: E702
    nuisance_noise_count = k[q:q + e]; q += e  # noqa: E702
    # fmt: on
    if o != f.shape[0] or q != k.shape[0]:
        raise ValueError("parameter buffers do not match the Params layout")
    return Params(
        scalars,
        gains,
        inverse_t,
        geometry,
        ground,
        ceiling,
        wall,
        ekf_process,
        gravity,
        ray_ticks,
        ekf_ticks,
        mocap_ticks,
        ekf_index,
        mocap_index,
        noise_offsets,
        settings,
        nuisance,
        nuisance_kernels,
        nuisance_state_start,
        nuisance_param_start,
        nuisance_noise_start,
        nuisance_noise_count,
    )


@kernel
def _build_views(ctx_address):
    """The state, parameters, address table and noise of the simulator whose context is at
    ``ctx_address``, as views of its buffers."""
    ctx = int_view(ctx_address, CTX_LEN)
    n, slots, substeps, rotors = ctx[CTX_N], ctx[CTX_SLOTS], ctx[CTX_SUBSTEPS], ctx[CTX_ROTORS]
    s = state_views(
        float_view(ctx[CTX_STATE_F], ctx[CTX_STATE_F_LEN]),
        int_view(ctx[CTX_STATE_I], ctx[CTX_STATE_I_LEN]),
        n,
        slots,
        rotors,
        ctx[CTX_N_NUISANCE_STATE],
    )
    p = params_views(
        float_view(ctx[CTX_PARAMS_F], ctx[CTX_PARAMS_F_LEN]),
        int_view(ctx[CTX_PARAMS_I], ctx[CTX_PARAMS_I_LEN]),
        substeps,
        ctx[CTX_N_GEOMETRY],
        ctx[CTX_N_GROUND],
        ctx[CTX_N_CEILING],
        ctx[CTX_N_WALL],
        rotors,
        ctx[CTX_N_EFFECTS],
        ctx[CTX_N_NUISANCE_PARAMS],
    )
    addresses = int_view(ctx[CTX_ADDRESSES], n * A_COLUMNS).reshape((n, A_COLUMNS))
    noise = float_view(ctx[CTX_NOISE], n * ctx[CTX_NOISE_COLUMNS]).reshape((n, ctx[CTX_NOISE_COLUMNS]))
    return s, p, addresses, noise


_build_views.compile((numba.types.int64,))
# the numba type of those views: built once per simulator (prepare_context), then each substep
# only reloads them (building 45 views per substep cost about 0.9 us, a tenth of a control step)
CONTEXT_VIEWS = _build_views.nopython_signatures[0].return_type


@kernel
def context_views_bytes():
    return size_of(CONTEXT_VIEWS)


@kernel
def prepare_context(ctx_address):
    """Store the simulator's views in its context's views block, for :func:`ipe_gym.sim_phases.control_substep`."""
    ctx = int_view(ctx_address, CTX_LEN)
    store_value(ctx[CTX_VIEWS], _build_views(ctx_address))


# ------------------------------------------------------------------ filled from Python, by name
_SCALAR_ENTRIES = {
    "rate_limit": P_RATE_LIMIT,
    "dt": P_DT,
    "max_thrust": P_MAX_THRUST,
    "exponent": P_EXPONENT,
    "gyro_noise": P_GYRO_NOISE,
    "acc_noise": P_ACC_NOISE,
    "mocap_position_noise": P_MOCAP_POS_NOISE,
    "mocap_attitude_noise": P_MOCAP_ATT_NOISE,
    "ekf_dt": P_EKF_DT,
    "measurement_var": P_MEAS_VAR,
    "observer_kp": P_OBS_KP,
    "observer_kv": P_OBS_KV,
}


def fill_scalars(scalars: np.ndarray, **values: float) -> None:
    """Write the P_* entries of ``scalars`` by name; each must be given exactly once."""
    if set(values) != set(_SCALAR_ENTRIES) or len(_SCALAR_ENTRIES) != N_SCALARS:
        missing, extra = set(_SCALAR_ENTRIES) - set(values), set(values) - set(_SCALAR_ENTRIES)
        raise RuntimeError(
            f"scalar parameters do not match the P_* entries (missing {sorted(missing)}, unknown {sorted(extra)})"
        )
    for name, value in values.items():
        scalars[_SCALAR_ENTRIES[name]] = value


def address_table(datas, body: int, ray_offset: int, contact_offset: int) -> np.ndarray:
    """(n, A_COLUMNS) int64: the addresses of the MjData arrays the phases read and write, per vehicle."""
    table = np.zeros((len(datas), A_COLUMNS), dtype=np.int64)
    for i, d in enumerate(datas):
        table[i, A_QPOS] = d.qpos.ctypes.data
        table[i, A_QVEL] = d.qvel.ctypes.data
        table[i, A_QACC] = d.qacc.ctypes.data
        table[i, A_CTRL] = d.ctrl.ctypes.data
        table[i, A_ACT] = d.act.ctypes.data
        table[i, A_XFRC] = d.xfrc_applied[body].ctypes.data
        table[i, A_XMAT] = d.xmat[body].ctypes.data
        table[i, A_RAYS] = d.sensordata[ray_offset:].ctypes.data
        table[i, A_CONTACT] = d.sensordata[contact_offset:].ctypes.data
    return table


def make_context(
    n: int,
    slots: int,
    substeps: int,
    rotors: int,
    state_buffers,
    params_buffers,
    params: Params,
    addresses: np.ndarray,
    noise: np.ndarray,
    ipe_kernels,
    n_nuisance_state: int,
) -> tuple[np.ndarray, np.ndarray]:
    """The context array of a simulator and the block its views are stored in (keep both alive):
    the buffers' addresses and sizes, the layout's sizes, the IPE kernels' addresses."""
    ctx = np.zeros(CTX_LEN, dtype=np.int64)
    ctx[CTX_N], ctx[CTX_SLOTS], ctx[CTX_SUBSTEPS], ctx[CTX_ROTORS] = n, slots, substeps, rotors
    slots_of = (
        (CTX_STATE_F, CTX_STATE_F_LEN),
        (CTX_STATE_I, CTX_STATE_I_LEN),
        (CTX_PARAMS_F, CTX_PARAMS_F_LEN),
        (CTX_PARAMS_I, CTX_PARAMS_I_LEN),
    )
    for (address, length), buffer in zip(slots_of, (*state_buffers, *params_buffers), strict=True):
        ctx[address], ctx[length] = buffer.ctypes.data, buffer.size
    ctx[CTX_N_GEOMETRY], ctx[CTX_N_GROUND] = params.geometry.size, params.ground.size
    ctx[CTX_N_CEILING], ctx[CTX_N_WALL] = params.ceiling.size, params.wall.size
    ctx[CTX_N_EFFECTS], ctx[CTX_N_NUISANCE_PARAMS] = params.nuisance_kernels.size, params.nuisance.size
    ctx[CTX_N_NUISANCE_STATE] = n_nuisance_state
    ctx[CTX_ADDRESSES], ctx[CTX_NOISE], ctx[CTX_NOISE_COLUMNS] = (
        addresses.ctypes.data,
        noise.ctypes.data,
        noise.shape[1],
    )
    ctx[CTX_IPE_GROUND], ctx[CTX_IPE_CEILING], ctx[CTX_IPE_WALL] = ipe_kernels
    views_block = np.zeros(context_views_bytes() // 8 + 1)
    ctx[CTX_VIEWS] = views_block.ctypes.data
    prepare_context(ctx.ctypes.data)
    return ctx, views_block
