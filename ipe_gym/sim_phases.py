"""The simulator's compiled substep: the two phases every vehicle runs each physics substep, the
control-callback bodies that run them inside ``mj_step``, and the compiled readout of the true
state (see :mod:`ipe_gym.sim` for the timing, :mod:`ipe_gym.sim_state` for the layout).
"""

from __future__ import annotations

import numpy as np

from ipe_gym.flight.control import attitude_rate_torque, mix
from ipe_gym.flight.estimator import ekf_predict, ekf_update, observer_predict, observer_update
from ipe_gym.flight.rotations import qeuler, qexp, qmul
from ipe_gym.kernels import kernel
from ipe_gym.mujoco_native import float_view, int_view, load_value
from ipe_gym.physics.effects import rotor_effects
from ipe_gym.physics.nuisance import OUT_ACC, OUT_FORCE, OUT_GYRO, OUT_RESPONSE, at, fill_inputs, run_nuisances
from ipe_gym.sim_state import (
    A_ACT,
    A_CONTACT,
    A_CTRL,
    A_QACC,
    A_QPOS,
    A_QVEL,
    A_RAYS,
    A_XFRC,
    A_XMAT,
    C_GYRO_COUNT,
    C_RING,
    C_STEP,
    CONTEXT_VIEWS,
    CTX_IPE_CEILING,
    CTX_IPE_GROUND,
    CTX_IPE_WALL,
    CTX_LEN,
    CTX_N,
    CTX_STEPPING,
    CTX_SUBSTEP,
    CTX_SUBSTEPS,
    CTX_VIEWS,
    P_ACC_NOISE,
    P_DT,
    P_EKF_DT,
    P_EXPONENT,
    P_GYRO_NOISE,
    P_MAX_THRUST,
    P_MEAS_VAR,
    P_MOCAP_ATT_NOISE,
    P_MOCAP_POS_NOISE,
    P_OBS_KP,
    P_OBS_KV,
    P_RATE_LIMIT,
    R_ATTITUDE,
    R_FINITE,
    R_OUTSIDE,
    R_POSITION,
    R_VELOCITY,
    S_LATENCY,
    S_MOTOR_MODE,
    S_N_VALUES,
)


@kernel(inline="always")
def phase_a(ground, ceiling, wall, i, j, addresses, noise, s, p):
    """Vehicle i at substep j, between mj_step1 and mj_step2.

    ground, ceiling, wall: the IPE models' kernel addresses.
    """
    sc = p.scalars
    if float_view(addresses[i, A_CONTACT], 1)[0] > 0:  # the contact sensor: contacts found this substep
        s.collided[i] = 1
    rotation = float_view(addresses[i, A_XMAT], 9)
    for k in range(9):
        s.rotation[i, k] = rotation[k]
    rotors = s.command.shape[1]
    effects_out = s.nuisance_outputs[i]  # the nuisance effects of the previous substep (IMU terms)
    qvel = float_view(addresses[i, A_QVEL], 6)
    for k in range(3):  # free joint: qvel[3:6] is the body-frame angular velocity
        g = (
            qvel[3 + k]
            + s.gyro_bias[i, k]
            + sc[P_GYRO_NOISE] * noise[i, p.noise_offsets[0] + 3 * j + k]
            + effects_out[at(OUT_GYRO, rotors) + k]
        )
        s.gyro[i, k] = g
        s.gyro_sum[i, k] += g
    act = float_view(addresses[i, A_ACT], rotors)
    if p.ray_ticks[j]:
        readings = float_view(addresses[i, A_RAYS], p.settings[S_N_VALUES])
        thrust = s.scratch[i, 3 + rotors : 3 + 2 * rotors]
        for r in range(rotors):
            thrust[r] = act[r] * sc[P_MAX_THRUST]
        rotor_effects(
            ground,
            ceiling,
            wall,
            readings,
            rotation,
            thrust,
            p.geometry,
            p.ground,
            p.ceiling,
            p.wall,
            s.thrust_ratio[i],
            s.wall_wrench[i],
            s.intensity[i],
            s.distance[i],
        )
    if p.settings[S_MOTOR_MODE] == 0:
        torque, rotor = s.scratch[i, :3], s.scratch[i, 3 : 3 + rotors]
        attitude_rate_torque(
            s.attitude_sp[i],
            s.estimated_euler[i],
            s.gyro[i],
            s.rate_integral[i],
            p.gains,
            sc[P_RATE_LIMIT],
            sc[P_DT],
            torque,
        )
        mix(s.thrust_sp[i], torque, p.inverse_t, sc[P_MAX_THRUST], rotor)
        for r in range(rotors):
            s.fraction[i, r] = rotor[r] / sc[P_MAX_THRUST]
        # the command (a power of the fraction) is read only between control steps, by the
        # observation channels, so only the last substep's is computed
        if j == p.ray_ticks.shape[0] - 1:  # ray_ticks has one entry per substep
            for r in range(rotors):
                s.command[i, r] = s.fraction[i, r] ** (1.0 / sc[P_EXPONENT])
    inputs = s.nuisance_inputs[i]
    fill_inputs(rotors, s.fraction[i], act, s.intensity[i], rotation, inputs)
    run_nuisances(
        p.nuisance_kernels,
        rotors,
        s.nuisance_state[i],
        p.nuisance_state_start,
        p.nuisance,
        p.nuisance_param_start,
        noise[i],
        p.nuisance_noise_start,
        p.nuisance_noise_count,
        j,
        inputs,
        effects_out,
    )
    ctrl = float_view(addresses[i, A_CTRL], rotors)
    for r in range(rotors):
        # the actuator moves response times its nominal step toward the target (1: MuJoCo's own lag)
        target = s.fraction[i, r] * s.thrust_ratio[i, r] * effects_out[r]
        ctrl[r] = act[r] + effects_out[at(OUT_RESPONSE, rotors) + r] * (target - act[r])
    xfrc = float_view(addresses[i, A_XFRC], 6)
    for k in range(6):
        total = effects_out[at(OUT_FORCE, rotors) + k]  # the force block, then the torque block
        for r in range(rotors):
            total += effects_out[r] * s.wall_wrench[i, r, k]
        xfrc[k] = total


@kernel(inline="always")
def phase_b(i, j, addresses, noise, s, p):
    """Vehicle i after substep j: motion-capture sampling and the estimator."""
    sc = p.scalars
    counters = s.counters[i]
    counters[C_STEP] += 1
    counters[C_GYRO_COUNT] += 1
    now = counters[C_STEP]
    deliver, poses = s.pending_deliver[i], s.pending_pose[i]
    slots = deliver.shape[0]
    if p.mocap_ticks[j]:
        slot = counters[C_RING]
        counters[C_RING] = (slot + 1) % slots
        deliver[slot] = now + p.settings[S_LATENCY]
        base = p.noise_offsets[3] + 6 * p.mocap_index[j]
        qpos = float_view(addresses[i, A_QPOS], 7)
        for k in range(3):
            poses[slot, k] = qpos[k] + sc[P_MOCAP_POS_NOISE] * noise[i, base + k]
        a = sc[P_MOCAP_ATT_NOISE]
        q = qmul(
            qpos[3],
            qpos[4],
            qpos[5],
            qpos[6],
            *qexp(a * noise[i, base + 3], a * noise[i, base + 4], a * noise[i, base + 5]),
        )
        for k in range(4):
            poses[slot, 3 + k] = q[k]
    if p.ekf_ticks[j]:
        count = counters[C_GYRO_COUNT]
        base = p.noise_offsets[2] + 3 * p.ekf_index[j]
        due = -1
        for slot in range(slots):  # the newest sample that has arrived; older ones are dropped
            if 0 <= deliver[slot] <= now:
                if due < 0 or deliver[slot] > deliver[due]:
                    due = slot
        for slot in range(slots):
            if 0 <= deliver[slot] <= now:
                deliver[slot] = -1
        gyro_mean = np.empty(3)
        force = np.empty(3)
        qacc = float_view(addresses[i, A_QACC], 3)
        rot = s.rotation[i]
        for k in range(3):
            force[k] = qacc[k] - p.gravity[k]
        for k in range(3):  # accelerometer: specific force in the body frame (R^T f)
            s.acc[i, k] = (
                rot[k] * force[0]
                + rot[3 + k] * force[1]
                + rot[6 + k] * force[2]
                + s.acc_bias[i, k]
                + sc[P_ACC_NOISE] * noise[i, base + k]
                + s.nuisance_outputs[i, at(OUT_ACC, s.command.shape[1]) + k]
            )
            gyro_mean[k] = s.gyro_sum[i, k] / count
            s.gyro_sum[i, k] = 0.0
        ekf_predict(s.ekf_quat[i], s.ekf_bias[i], s.ekf_cov[i], gyro_mean, sc[P_EKF_DT], p.ekf_process)
        observer_predict(s.observer_position[i], s.observer_velocity[i], s.acc[i], s.ekf_quat[i], sc[P_EKF_DT])
        if due >= 0:
            pose = poses[due]
            ekf_update(s.ekf_quat[i], s.ekf_bias[i], s.ekf_cov[i], pose[3:7].copy(), sc[P_MEAS_VAR])
            observer_update(s.observer_position[i], s.observer_velocity[i], pose[:3].copy(), sc[P_OBS_KP], sc[P_OBS_KV])
            e = qeuler(pose[3], pose[4], pose[5], pose[6])
            for k in range(3):
                s.measured_euler[i, k] = e[k]
        q = s.ekf_quat[i]
        e = qeuler(q[0], q[1], q[2], q[3])
        for k in range(3):
            s.estimated_euler[i, k] = e[k]
        counters[C_GYRO_COUNT] = 0


@kernel
def control_substep(ctx_address, i):
    """MuJoCo's control callback for vehicle i: phase B of the previous substep, then phase A."""
    ctx = int_view(ctx_address, CTX_LEN)
    if ctx[CTX_STEPPING] == 0:  # an mj_forward or mj_step of this data outside a control step
        return
    s, p, addresses, noise = load_value(ctx[CTX_VIEWS], CONTEXT_VIEWS)
    j = ctx[CTX_SUBSTEP]
    if j > 0:
        phase_b(i, j - 1, addresses, noise, s, p)
    phase_a(ctx[CTX_IPE_GROUND], ctx[CTX_IPE_CEILING], ctx[CTX_IPE_WALL], i, j, addresses, noise, s, p)
    ctx[CTX_SUBSTEP] = j + 1


@kernel
def finish_control_steps(ctx_address, nq, arena, readout):
    """Phase B of every vehicle's last substep, once ``mj_step`` has returned for all of them (each
    vehicle's phase B reads and writes only its own state), and the readout of their state."""
    ctx = int_view(ctx_address, CTX_LEN)
    s, p, addresses, noise = load_value(ctx[CTX_VIEWS], CONTEXT_VIEWS)
    for i in range(ctx[CTX_N]):
        phase_b(i, ctx[CTX_SUBSTEPS] - 1, addresses, noise, s, p)
        read_vehicle(addresses, i, nq, arena, readout)
    ctx[CTX_SUBSTEP] = 0


@kernel(inline="always")
def read_vehicle(addresses, i, nq, arena, readout):
    """Row i of the readout (the R_* columns): vehicle i's position (m) and velocity (m/s) in the
    world frame, its ZYX Euler attitude (rad), whether all nq of its qpos are finite and whether its
    centre of mass lies outside ``arena`` (2, 3), the low and the high corner, m."""
    qpos, qvel = float_view(addresses[i, A_QPOS], nq), float_view(addresses[i, A_QVEL], 6)
    finite, outside = 1.0, 0.0
    for k in range(nq):
        if not np.isfinite(qpos[k]):
            finite = 0.0
    e = qeuler(qpos[3], qpos[4], qpos[5], qpos[6])
    for k in range(3):
        readout[i, R_POSITION + k], readout[i, R_VELOCITY + k], readout[i, R_ATTITUDE + k] = qpos[k], qvel[k], e[k]
        if qpos[k] < arena[0, k] or qpos[k] > arena[1, k]:
            outside = 1.0
    readout[i, R_FINITE], readout[i, R_OUTSIDE] = finite, outside


@kernel
def read_vehicles(addresses, nq, arena, readout):
    """Every row of the readout (see :func:`read_vehicle`)."""
    for i in range(addresses.shape[0]):
        read_vehicle(addresses, i, nq, arena, readout)
