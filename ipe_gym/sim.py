"""n quadrotors flying in one scene: MuJoCo physics, IPE forces, sensors, estimator and controllers.

One compiled model is shared by n ``MjData`` (one per vehicle). A single env is the case n = 1; the
native vector env steps n vehicles in one call. Timing within one control step
(``control.position.rate_hz``, 20 Hz; physics 2 ms, so 25 substeps):

- position PID: once, at the start of the step (NumPy, batched over vehicles);
- attitude and rate PID, mixer, motor commands, wake noise: every substep (500 Hz);
- rays (rangefinders) and IPE forces: ``proximity.ray_rate_hz`` (100 Hz); MuJoCo evaluates the
  sensors only on those substeps (the sensor stage is switched off on the others);
- EKF and translational observer prediction: ``estimator.rate_hz`` (100 Hz);
- motion capture: sampled at ``sensors.mocap.rate_hz`` (120 Hz), delivered ``latency`` later.

Every rate must be a whole multiple of the control rate, so all vehicles share one schedule.

The 500 Hz loop is compiled (numba). Each substep is two compiled phases around MuJoCo's
``mj_step1``/``mj_step2``: phase A (per vehicle) reads the state, casts the IPE effects on ray
substeps, runs the attitude/rate loop, mixer and wake and writes ``ctrl`` and ``xfrc_applied``;
phase B (all vehicles) samples motion capture and runs the estimator. Where MuJoCo's C functions
can be called from compiled code (:mod:`ipe_gym.mujoco_native`), the whole control step is one
compiled call; otherwise a Python loop calls MuJoCo and the same two phases, with identical results.
"""

from __future__ import annotations

import os
from typing import Any, Mapping, NamedTuple, Sequence

import mujoco
import numba
import numpy as np

from ipe_gym.config import positive
from ipe_gym.flight.control import GRAVITY, AttitudeRateController, Mixer, PositionController, attitude_rate_torque, mix
from ipe_gym.flight.estimator import (
    AttitudeEKF,
    TranslationObserver,
    ekf_predict,
    ekf_update,
    observer_predict,
    observer_update,
)
from ipe_gym.flight.rotations import qeuler, qexp, qmul, quat_from_euler, wrap_angle
from ipe_gym.flight.sensors import make_imu_noise, make_mocap
from ipe_gym.mujoco_native import float_view, int_view, native_step_available, step_functions, struct_offsets
from ipe_gym.physics.effects import ProximityEffects, RotorEffects, rotor_effects
from ipe_gym.physics.motors import make_thrust_curve
from ipe_gym.physics.wake import make_wake, wake_gust
from ipe_gym.scene import BuiltScene, build_scene

SENSOR_OFF = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
NATIVE_ENV_VAR = "IPE_GYM_NATIVE"  # "0" forces the Python loop (tests compare the two)

# columns of the per-vehicle address table
A_QPOS, A_QVEL, A_QACC, A_CTRL, A_ACT, A_XFRC, A_XMAT, A_RAYS, A_NCON, A_DATA = range(10)
# entries of the scalar parameter vector
(P_RATE_LIMIT, P_DT, P_MAX_THRUST, P_EXPONENT, P_WAKE_DECAY, P_WAKE_DRIVE, P_WAKE_BASE, P_WAKE_GAIN,
 P_GYRO_NOISE, P_ACC_NOISE, P_MOCAP_POS_NOISE, P_MOCAP_ATT_NOISE, P_EKF_DT, P_MEAS_VAR, P_OBS_KP, P_OBS_KV,
 P_LATENCY, P_MOTOR_MODE, P_N_VALUES) = range(19)
# entries of the integer counters
C_STEP, C_GYRO_COUNT, C_RING = range(3)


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
    command: np.ndarray  # (n, 4) u in [0, 1]
    fraction: np.ndarray  # (n, 4) commanded T / T_max before the IPE factor
    wake_state: np.ndarray  # (n, 4)
    sigma: np.ndarray  # (n, 4) wake intensity
    thrust_ratio: np.ndarray  # (n, 4)
    wall_wrench: np.ndarray  # (n, 4, 6)
    intensity: np.ndarray  # (n, 4)
    distance: np.ndarray  # (n, 3) d_ground, d_ceiling, d_wall
    ekf_quat: np.ndarray  # (n, 4)
    ekf_bias: np.ndarray  # (n, 3)
    ekf_cov: np.ndarray  # (n, 6, 6)
    observer_position: np.ndarray  # (n, 3)
    observer_velocity: np.ndarray  # (n, 3)
    pending_deliver: np.ndarray  # (slots,) global step at which a motion-capture sample arrives, -1 free
    pending_pose: np.ndarray  # (slots, n, 7) position and quaternion
    counters: np.ndarray  # (3,) int64: global step, gyro samples since the EKF step, ring write slot
    collided: np.ndarray  # (n,) bool, any contact during the control step


class Params(NamedTuple):
    scalars: np.ndarray
    gains: np.ndarray  # (5, 3) attitude/rate gains and inertia
    inverse_t: np.ndarray  # (4, 4) mixer
    geometry: np.ndarray  # effects kernel geometry
    ground: np.ndarray
    ceiling: np.ndarray
    wall: np.ndarray
    ekf_process: np.ndarray  # (6,)
    gravity: np.ndarray  # (3,)
    ray_ticks: np.ndarray  # (substeps,) bool
    ekf_ticks: np.ndarray
    mocap_ticks: np.ndarray
    ekf_index: np.ndarray  # (substeps,) int64: which EKF step of the control step ends at substep j
    mocap_index: np.ndarray
    noise_offsets: np.ndarray  # (4,) int64: where the gyro, wake, accelerometer, mocap draws start


def tick_substeps(rate_hz: float, control_hz: float, substeps: int, key: str) -> np.ndarray:
    """Boolean mask (substeps,) of the substeps that end a tick of a ``rate_hz`` process."""
    per_step = rate_hz / control_hz
    if per_step < 1 or abs(per_step - round(per_step)) > 1e-9 or round(per_step) > substeps:
        raise ValueError(
            f"config key '{key}' must be a whole multiple of the control rate {control_hz:g} Hz "
            f"and at most the physics rate, got {rate_hz:g}"
        )
    k = int(round(per_step))
    mask = np.zeros(substeps, dtype=bool)
    mask[[int(round((m + 1) * substeps / k)) - 1 for m in range(k)]] = True
    return mask


@numba.njit(cache=True)
def phase_a(ground, ceiling, wall, i, j, addresses, noise, s, p):
    """Vehicle i at substep j, between mj_step1 and mj_step2; ground, ceiling, wall: the IPE model kinds."""
    sc = p.scalars
    if int_view(addresses[i, A_NCON], 1)[0] > 0:
        s.collided[i] = True
    qvel = float_view(addresses[i, A_QVEL], 6)
    for k in range(3):  # free joint: qvel[3:6] is the body-frame angular velocity
        g = qvel[3 + k] + s.gyro_bias[i, k] + sc[P_GYRO_NOISE] * noise[i, p.noise_offsets[0] + 3 * j + k]
        s.gyro[i, k] = g
        s.gyro_sum[i, k] += g
    if p.ray_ticks[j]:
        readings = float_view(addresses[i, A_RAYS], int(sc[P_N_VALUES]))
        rotation = float_view(addresses[i, A_XMAT], 9)
        act = float_view(addresses[i, A_ACT], 4)
        thrust = np.empty(4)
        for r in range(4):
            thrust[r] = act[r] * sc[P_MAX_THRUST]
        rotor_effects(ground, ceiling, wall, readings, rotation, thrust, p.geometry, p.ground, p.ceiling,
                      p.wall, s.thrust_ratio[i], s.wall_wrench[i], s.intensity[i], s.distance[i])
        for r in range(4):
            s.sigma[i, r] = sc[P_WAKE_BASE] + sc[P_WAKE_GAIN] * s.intensity[i, r]
    if sc[P_MOTOR_MODE] == 0.0:
        torque = np.empty(3)
        rotor = np.empty(4)
        attitude_rate_torque(s.attitude_sp[i], s.estimated_euler[i], s.gyro[i], s.rate_integral[i],
                             p.gains, sc[P_RATE_LIMIT], sc[P_DT], torque)
        mix(s.thrust_sp[i], torque, p.inverse_t, sc[P_MAX_THRUST], rotor)
        for r in range(4):
            s.fraction[i, r] = rotor[r] / sc[P_MAX_THRUST]
            s.command[i, r] = s.fraction[i, r] ** (1.0 / sc[P_EXPONENT])
    drive = np.empty(4)
    for r in range(4):
        drive[r] = sc[P_WAKE_DRIVE] * noise[i, p.noise_offsets[1] + 4 * j + r]
    gust = np.empty(4)
    wake_gust(s.wake_state[i], drive, sc[P_WAKE_DECAY], s.sigma[i], gust)
    ctrl = float_view(addresses[i, A_CTRL], 4)
    for r in range(4):
        ctrl[r] = s.fraction[i, r] * s.thrust_ratio[i, r] * gust[r]
    xfrc = float_view(addresses[i, A_XFRC], 6)
    for k in range(6):
        total = 0.0
        for r in range(4):
            total += gust[r] * s.wall_wrench[i, r, k]
        xfrc[k] = total


@numba.njit(cache=True)
def phase_b(j, addresses, noise, s, p):
    """All vehicles after substep j: motion-capture sampling and the estimator."""
    sc = p.scalars
    n = addresses.shape[0]
    s.counters[C_STEP] += 1
    s.counters[C_GYRO_COUNT] += 1
    now = s.counters[C_STEP]
    slots = s.pending_deliver.shape[0]
    if p.mocap_ticks[j]:
        slot = s.counters[C_RING]
        s.counters[C_RING] = (slot + 1) % slots
        s.pending_deliver[slot] = now + int(sc[P_LATENCY])
        base = p.noise_offsets[3] + 6 * p.mocap_index[j]
        for i in range(n):
            qpos = float_view(addresses[i, A_QPOS], 7)
            for k in range(3):
                s.pending_pose[slot, i, k] = qpos[k] + sc[P_MOCAP_POS_NOISE] * noise[i, base + k]
            a = sc[P_MOCAP_ATT_NOISE]
            q = qmul(qpos[3], qpos[4], qpos[5], qpos[6],
                     *qexp(a * noise[i, base + 3], a * noise[i, base + 4], a * noise[i, base + 5]))
            for k in range(4):
                s.pending_pose[slot, i, 3 + k] = q[k]
    if p.ekf_ticks[j]:
        count = s.counters[C_GYRO_COUNT]
        base = p.noise_offsets[2] + 3 * p.ekf_index[j]
        due = -1
        for slot in range(slots):  # the newest sample that has arrived; older ones are dropped
            if 0 <= s.pending_deliver[slot] <= now:
                if due < 0 or s.pending_deliver[slot] > s.pending_deliver[due]:
                    due = slot
        for slot in range(slots):
            if 0 <= s.pending_deliver[slot] <= now:
                s.pending_deliver[slot] = -1
        gyro_mean = np.empty(3)
        force = np.empty(3)
        for i in range(n):
            qacc = float_view(addresses[i, A_QACC], 3)
            rot = float_view(addresses[i, A_XMAT], 9)
            for k in range(3):
                force[k] = qacc[k] - p.gravity[k]
            for k in range(3):  # accelerometer: specific force in the body frame (R^T f)
                s.acc[i, k] = (rot[k] * force[0] + rot[3 + k] * force[1] + rot[6 + k] * force[2]
                               + s.acc_bias[i, k] + sc[P_ACC_NOISE] * noise[i, base + k])
                gyro_mean[k] = s.gyro_sum[i, k] / count
                s.gyro_sum[i, k] = 0.0
            ekf_predict(s.ekf_quat[i], s.ekf_bias[i], s.ekf_cov[i], gyro_mean, sc[P_EKF_DT], p.ekf_process)
            observer_predict(s.observer_position[i], s.observer_velocity[i], s.acc[i], s.ekf_quat[i], sc[P_EKF_DT])
            if due >= 0:
                pose = s.pending_pose[due, i]
                ekf_update(s.ekf_quat[i], s.ekf_bias[i], s.ekf_cov[i], pose[3:7].copy(), sc[P_MEAS_VAR])
                observer_update(s.observer_position[i], s.observer_velocity[i], pose[:3].copy(),
                                sc[P_OBS_KP], sc[P_OBS_KV])
                e = qeuler(pose[3], pose[4], pose[5], pose[6])
                for k in range(3):
                    s.measured_euler[i, k] = e[k]
            q = s.ekf_quat[i]
            e = qeuler(q[0], q[1], q[2], q[3])
            for k in range(3):
                s.estimated_euler[i, k] = e[k]
        s.counters[C_GYRO_COUNT] = 0


@numba.njit(cache=True)
def native_control_step(step1, step2, ground, ceiling, wall, model_address, flags_address, flags_rays, flags_fast,
                        addresses, noise, s, p):
    """One control step of every vehicle, MuJoCo included: ``step1``/``step2`` are MuJoCo's
    ``mj_step1``/``mj_step2`` as ctypes functions, called on the raw model and data addresses."""
    flags = int_view(flags_address, 1)
    for j in range(p.ray_ticks.shape[0]):
        flags[0] = flags_rays if p.ray_ticks[j] else flags_fast
        for i in range(addresses.shape[0]):
            step1(model_address, addresses[i, A_DATA])
            phase_a(ground, ceiling, wall, i, j, addresses, noise, s, p)
            step2(model_address, addresses[i, A_DATA])
        phase_b(j, addresses, noise, s, p)


class FlightSimulator:
    """n vehicles of one configuration (see :func:`ipe_gym.config.build_config`)."""

    def __init__(self, config: Mapping[str, Any], n: int = 1, scene: BuiltScene | None = None):
        self.config = config
        self.scene = scene or build_scene(config)
        self.model = self.scene.model
        self.n = n
        self.datas = [mujoco.MjData(self.model) for _ in range(n)]
        model, body = self.model, self.scene.body_id
        self.body_id = body
        self.timestep = float(model.opt.timestep)
        control_hz = positive(config["control"]["position"]["rate_hz"], "control.position.rate_hz")
        substeps = 1.0 / (control_hz * self.timestep)
        if abs(substeps - round(substeps)) > 1e-6:
            raise ValueError(f"config key 'control.position.rate_hz' must divide the physics rate {1 / self.timestep:g} Hz")
        self.substeps = int(round(substeps))
        self.control_dt = self.substeps * self.timestep
        ray_ticks = tick_substeps(config["proximity"]["ray_rate_hz"], control_hz, self.substeps, "proximity.ray_rate_hz")
        ekf_ticks = tick_substeps(config["estimator"]["rate_hz"], control_hz, self.substeps, "estimator.rate_hz")
        noise_scale = config["noise_scale"]
        self.mocap = make_mocap(config["sensors"]["mocap"], noise_scale)
        mocap_ticks = tick_substeps(self.mocap.rate_hz, control_hz, self.substeps, "sensors.mocap.rate_hz")
        self.latency_steps = int(round(self.mocap.latency / self.timestep))
        self.imu = make_imu_noise(config["sensors"]["imu"], noise_scale)
        self.wake = make_wake(config["wake"], noise_scale, self.timestep)
        self.curve = make_thrust_curve(config["motor"])
        self.effects_model = ProximityEffects(config["proximity"], self.scene.layout)

        self.mass = float(model.body_subtreemass[body])
        self.inertia = model.body_inertia[body].copy()
        layout = self.scene.layout
        self.rotor_radius = layout.rotor_radius
        self.mixer = Mixer(layout.rotor_positions, self.scene.rotor_gear_yaw, self.curve.max_thrust)
        self.position_ctrl = PositionController(config["control"]["position"], self.mass, 4 * self.curve.max_thrust, n)
        self.attitude_ctrl = AttitudeRateController(
            config["control"]["attitude"], config["control"]["rate"], self.inertia, n
        )
        self.ekf = AttitudeEKF(config["estimator"], n)
        self.observer = TranslationObserver(config["estimator"], 1.0 / self.mocap.rate_hz, n)
        self.hover_thrust = self.mixer(np.array([self.mass * GRAVITY]), np.zeros((1, 3)))[0]

        # draws per vehicle and control step: gyro (3) and wake (4) each substep, accelerometer (3)
        # each EKF step, motion-capture position and attitude (6) each sample
        n_ekf, n_mocap = int(ekf_ticks.sum()), int(mocap_ticks.sum())
        self._draws = self.substeps * 7 + n_ekf * 3 + n_mocap * 6
        self.params = Params(
            scalars=np.array([
                self.attitude_ctrl.integral_limit, self.timestep, self.curve.max_thrust, self.curve.exponent,
                self.wake.decay, self.wake.drive, self.wake.base_intensity, self.wake.proximity_gain,
                self.imu.gyro_noise, self.imu.acc_noise, self.mocap.position_noise, self.mocap.attitude_noise,
                self.ekf.dt, self.ekf.measurement_var, self.observer.position_gain, self.observer.velocity_gain,
                self.latency_steps, 0.0, layout.n_values,
            ], dtype=float),
            gains=self.attitude_ctrl.gains, inverse_t=self.mixer.inverse_t,
            geometry=self.effects_model.geometry, ground=self.effects_model.ground_params,
            ceiling=self.effects_model.ceiling_params, wall=self.effects_model.wall_params,
            ekf_process=self.ekf.process, gravity=model.opt.gravity.copy(),
            ray_ticks=ray_ticks, ekf_ticks=ekf_ticks, mocap_ticks=mocap_ticks,
            ekf_index=np.cumsum(ekf_ticks) - 1, mocap_index=np.cumsum(mocap_ticks) - 1,
            noise_offsets=np.array([0, 3 * self.substeps, 7 * self.substeps, 7 * self.substeps + 3 * n_ekf], dtype=np.int64),
        )
        self.effects = RotorEffects.empty(n)
        self.state = self._allocate_state(n)
        self._addresses = self._address_table()
        self.native = native_step_available() and os.environ.get(NATIVE_ENV_VAR, "1") != "0"
        if self.native:
            self._step_functions = step_functions()
            self._flags_address = self.model._address + struct_offsets()[0]
        self.position_sp, self.velocity_sp, self.yaw_sp = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n)

    # ------------------------------------------------------------------ state
    def _allocate_state(self, n: int) -> State:
        # a sample waits latency_steps, then up to one EKF period until an EKF step consumes it
        sample_gap = np.diff(np.flatnonzero(self.params.mocap_ticks)).min(initial=self.substeps)
        ekf_gap = np.diff(np.flatnonzero(self.params.ekf_ticks)).max(initial=self.substeps)
        slots = (self.latency_steps + int(ekf_gap)) // max(1, int(sample_gap)) + 2
        z3, z4 = np.zeros((n, 3)), np.zeros((n, 4))
        state = State(
            attitude_sp=z3.copy(), thrust_sp=np.zeros(n), estimated_euler=z3.copy(), measured_euler=z3.copy(),
            rate_integral=self.attitude_ctrl.integral, gyro=z3.copy(), gyro_sum=z3.copy(), acc=z3.copy(),
            gyro_bias=z3.copy(), acc_bias=z3.copy(), command=z4.copy(), fraction=z4.copy(),
            wake_state=z4.copy(), sigma=z4.copy(), thrust_ratio=self.effects.thrust_ratio,
            wall_wrench=self.effects.wall_wrench, intensity=self.effects.intensity, distance=self.effects.distance,
            ekf_quat=self.ekf.quat, ekf_bias=self.ekf.bias, ekf_cov=self.ekf.cov,
            observer_position=self.observer.position, observer_velocity=self.observer.velocity,
            pending_deliver=np.full(slots, -1, dtype=np.int64), pending_pose=np.zeros((slots, n, 7)),
            counters=np.zeros(3, dtype=np.int64), collided=np.zeros(n, dtype=bool),
        )
        self._fill_steady_pending(state)
        return state

    def _fill_steady_pending(self, state: State) -> None:
        """The measurements in flight at a control-step boundary once the schedule has run for a
        while. Starting from this state (rather than an empty queue) makes every episode see the
        same measurement timing, whenever it is reset; ``reset`` fills its rows with the start pose."""
        s, now, slot = self.substeps, int(state.counters[C_STEP]), 0
        ticks = np.flatnonzero(self.params.mocap_ticks)
        for back in range(self.latency_steps // s + 2, 0, -1):
            for j in ticks:
                deliver = now - back * s + j + 1 + self.latency_steps
                if deliver > now:
                    state.pending_deliver[slot] = deliver
                    state.pending_pose[slot, :, 3] = 1.0
                    slot += 1
        state.counters[C_RING] = slot % state.pending_deliver.shape[0]

    def _address_table(self) -> np.ndarray:
        body, offset = self.body_id, self.scene.ray_sensor_offset
        offsets = struct_offsets()
        ncon_offset = offsets[1] if offsets is not None else 0
        table = np.zeros((self.n, 10), dtype=np.int64)
        for i, d in enumerate(self.datas):
            table[i, A_QPOS] = d.qpos.ctypes.data
            table[i, A_QVEL] = d.qvel.ctypes.data
            table[i, A_QACC] = d.qacc.ctypes.data
            table[i, A_CTRL] = d.ctrl.ctypes.data
            table[i, A_ACT] = d.act.ctypes.data
            table[i, A_XFRC] = d.xfrc_applied[body].ctypes.data
            table[i, A_XMAT] = d.xmat[body].ctypes.data
            table[i, A_RAYS] = d.sensordata[offset:].ctypes.data
            table[i, A_DATA] = d._address if ncon_offset else 0
            table[i, A_NCON] = d._address + ncon_offset if ncon_offset else 0
        # where ncon's place in mjData is unknown, the Python loop copies it into a buffer of ours
        self._ncon_buffer = None if ncon_offset else np.zeros((self.n, 1), dtype=np.int32)
        if self._ncon_buffer is not None:
            table[:, A_NCON] = [row.ctypes.data for row in self._ncon_buffer]
        return table

    def reset(self, i: int, position: np.ndarray, yaw: float, rng: np.random.Generator,
              obstacle_offsets: np.ndarray | None = None) -> None:
        """Put vehicle i at rest, hovering at ``position`` (m) with ``yaw`` (rad); ``obstacle_offsets``
        (n_mocap, 3) m move the scene's movable obstacles for this vehicle (default: none)."""
        model, d, s = self.model, self.datas[i], self.state
        mujoco.mj_resetData(model, d)
        if obstacle_offsets is not None:
            d.mocap_pos[:] = obstacle_offsets
        quat = quat_from_euler(np.array([0.0, 0.0, yaw]))
        d.qpos[:3], d.qpos[3:7] = position, quat
        d.act[:] = self.hover_thrust / self.curve.max_thrust
        effects = self._sense(i)
        for name in ("thrust_ratio", "wall_wrench", "intensity", "distance"):
            getattr(self.effects, name)[i] = getattr(effects, name)[0]
        s.sigma[i] = self.wake.base_intensity + self.wake.proximity_gain * effects.intensity[0]
        # trim: rotor thrusts that hold the weight and cancel the wall torque; the commands that,
        # times the IPE ratio, give them; integrators preloaded so the controllers keep them
        wall = effects.wall_wrench[0].sum(axis=0)
        body_torque = d.xmat[self.body_id].reshape(3, 3).T @ wall[3:]
        rotor_thrust = self.mixer(np.array([self.mass * GRAVITY]), -body_torque[None])[0]
        d.act[:] = rotor_thrust / self.curve.max_thrust
        s.fraction[i] = d.act / effects.thrust_ratio[0]
        s.command[i] = self.curve.command(s.fraction[i])
        d.ctrl[:] = d.act
        total = s.fraction[i].sum() * self.curve.max_thrust
        trim = np.array([-wall[0] / self.mass, -wall[1] / self.mass, total / self.mass - GRAVITY])
        self.position_ctrl.reset(i, trim)
        self.attitude_ctrl.reset(i, -body_torque)
        self.ekf.reset(i, quat)
        self.observer.reset(i, position)
        self.position_sp[i], self.velocity_sp[i], self.yaw_sp[i] = position, 0.0, yaw
        s.attitude_sp[i], s.thrust_sp[i] = (0.0, 0.0, yaw), total
        s.estimated_euler[i] = s.measured_euler[i] = (0.0, 0.0, yaw)
        s.gyro_bias[i] = self.imu.gyro_bias * rng.standard_normal(3)
        s.acc_bias[i] = self.imu.acc_bias * rng.standard_normal(3)
        s.wake_state[i] = rng.standard_normal(4)  # start in the stationary distribution
        s.gyro[i] = s.gyro_bias[i]
        s.gyro_sum[i] = 0.0
        s.acc[i] = np.array([0.0, 0.0, GRAVITY]) + s.acc_bias[i]
        s.collided[i] = d.ncon > 0
        s.pending_pose[:, i, :3] = position  # measurements in flight now describe the reset pose
        s.pending_pose[:, i, 3:] = quat

    def _sense(self, i: int) -> RotorEffects:
        """Ray effects of vehicle i at its current state (forces a full forward pass)."""
        d = self.datas[i]
        flags = self.model.opt.disableflags
        self.model.opt.disableflags = flags & ~SENSOR_OFF
        mujoco.mj_forward(self.model, d)
        self.model.opt.disableflags = flags
        readings = d.sensordata[self.scene.ray_sensor_offset:][None, : self.scene.layout.n_values]
        return self.effects_model.evaluate(readings, d.xmat[self.body_id].reshape(1, 3, 3),
                                           (d.act * self.curve.max_thrust)[None])

    # ------------------------------------------------------------------ step
    def step(self, rngs: Sequence[np.random.Generator], motor_command: np.ndarray | None = None,
             active: np.ndarray | None = None) -> None:
        """Advance every vehicle one control step toward ``position_sp``/``velocity_sp``/``yaw_sp``,
        or hold ``motor_command`` (n, 4) in [0, 1] when given (the controllers are bypassed).

        Vehicles where ``active`` (n,) is False draw no random numbers (their step is about to be
        discarded by a reset), so each vehicle's stream matches a single env's."""
        s, p = self.state, self.params
        noise = np.zeros((self.n, self._draws))
        for i, rng in enumerate(rngs):
            if active is None or active[i]:
                noise[i] = rng.standard_normal(self._draws)
        if motor_command is None:
            p.scalars[P_MOTOR_MODE] = 0.0
            self.position_ctrl(self.observer.position, self.observer.velocity, self.position_sp, self.velocity_sp,
                               s.estimated_euler, self.yaw_sp, s.attitude_sp, s.thrust_sp)
        else:
            p.scalars[P_MOTOR_MODE] = 1.0
            s.command[:] = np.clip(motor_command, 0.0, 1.0)
            s.fraction[:] = self.curve.thrust_fraction(s.command)
        s.collided[:] = False
        flags = self.model.opt.disableflags
        try:
            if self.native:
                native_control_step(*self._step_functions, *self.effects_model.kinds, self.model._address, self._flags_address, flags & ~SENSOR_OFF,
                                   flags | SENSOR_OFF, self._addresses, noise, s, p)
            else:
                self._python_control_step(flags, noise)
        finally:
            self.model.opt.disableflags = flags
        self._check_finite()

    def _python_control_step(self, flags: int, noise: np.ndarray) -> None:
        s, p, model = self.state, self.params, self.model
        for j in range(self.substeps):
            model.opt.disableflags = flags & ~SENSOR_OFF if p.ray_ticks[j] else flags | SENSOR_OFF
            for i, d in enumerate(self.datas):
                mujoco.mj_step1(model, d)
                if self._ncon_buffer is not None:
                    self._ncon_buffer[i, 0] = d.ncon
                phase_a(*self.effects_model.kinds, i, j, self._addresses, noise, s, p)
                mujoco.mj_step2(model, d)
            phase_b(j, self._addresses, noise, s, p)

    def _check_finite(self) -> None:
        for i, d in enumerate(self.datas):
            if d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0 or not np.all(np.isfinite(d.qpos)):
                raise RuntimeError(f"vehicle {i}: the simulation became unstable (non-finite state at t = {d.time:.3f} s)")

    # ------------------------------------------------------------------ readouts
    @property
    def attitude_error(self) -> np.ndarray:
        """(n, 3) the paper's Theta_e: EKF roll, pitch, yaw minus the measured ones (rad)."""
        return wrap_angle(self.state.estimated_euler - self.state.measured_euler)

    def true_state(self, i: int) -> dict[str, np.ndarray]:
        d = self.datas[i]
        quat = d.qpos[3:7].copy()
        return {"position": d.qpos[:3].copy(), "velocity": d.qvel[:3].copy(),
                "attitude": np.array(qeuler(quat[0], quat[1], quat[2], quat[3]))}
