"""n quadrotors flying in one scene: MuJoCo physics, IPE forces, sensors, estimator and controllers.

One compiled model is shared by n ``MjData`` (one per vehicle); the controller, IPE, noise and
estimator math runs batched over the n vehicles in NumPy. A single env is the case n = 1.

Timing within one control step (``control.position.rate_hz``, 20 Hz; physics 2 ms, so 25 substeps):

- position PID: once, at the start of the step;
- attitude and rate PID, mixer, motor commands, wake noise: every substep (500 Hz);
- rays (rangefinders) and IPE forces: ``proximity.ray_rate_hz`` (100 Hz); MuJoCo evaluates the
  sensors only on those substeps (the sensor stage is switched off on the others);
- EKF and translational observer prediction: ``estimator.rate_hz`` (100 Hz);
- motion capture: sampled at ``sensors.mocap.rate_hz`` (120 Hz), delivered ``latency`` later.

Every rate must be a whole multiple of the control rate so all vehicles share one schedule.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import mujoco
import numpy as np

from ipe_gym.config import positive
from ipe_gym.flight.control import GRAVITY, AttitudeRateController, Mixer, PositionController
from ipe_gym.flight.estimator import AttitudeEKF, TranslationObserver
from ipe_gym.flight.rotations import euler_from_quat, quat_from_euler, quat_from_rotvec, quat_multiply, wrap_angle
from ipe_gym.flight.sensors import make_imu_noise, make_mocap
from ipe_gym.physics.effects import ProximityEffects, RotorEffects
from ipe_gym.physics.motors import make_thrust_curve
from ipe_gym.physics.wake import make_wake
from ipe_gym.scene import BuiltScene, build_scene

_SENSOR_OFF = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)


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


@dataclass
class _PendingMocap:
    deliver_at: int
    position: np.ndarray  # (n, 3)
    quat: np.ndarray  # (n, 4)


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
        self.ray_ticks = tick_substeps(config["proximity"]["ray_rate_hz"], control_hz, self.substeps, "proximity.ray_rate_hz")
        self.ekf_ticks = tick_substeps(config["estimator"]["rate_hz"], control_hz, self.substeps, "estimator.rate_hz")
        noise_scale = config["noise_scale"]
        self.mocap = make_mocap(config["sensors"]["mocap"], noise_scale)
        self.mocap_ticks = tick_substeps(self.mocap.rate_hz, control_hz, self.substeps, "sensors.mocap.rate_hz")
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
            config["control"]["attitude"], config["control"]["rate"], self.inertia, self.timestep, n
        )
        self.ekf = AttitudeEKF(config["estimator"], n)
        self.observer = TranslationObserver(config["estimator"], 1.0 / self.mocap.rate_hz, n)
        self.hover_thrust = self.mixer(np.array([self.mass * GRAVITY]), np.zeros((1, 3)))[0]

        # draws per env and control step: gyro (3) and wake (4) each substep, accelerometer (3) each
        # EKF tick, mocap position and attitude (6) each mocap sample
        self._n_ekf, self._n_mocap = int(self.ekf_ticks.sum()), int(self.mocap_ticks.sum())
        self._draws = self.substeps * 7 + self._n_ekf * 3 + self._n_mocap * 6
        self._ray_slice = slice(self.scene.ray_sensor_offset, self.scene.ray_sensor_offset + layout.n_values)
        self._global_step = 0
        self._allocate(n)
        self._pending = self._steady_pending()

    def _steady_pending(self) -> list[_PendingMocap]:
        """The measurements in flight at a control-step boundary once the schedule has run for a
        while. Starting from this state (rather than an empty queue) makes every episode see the
        same measurement timing, whenever it is reset; ``reset`` fills its rows with the start pose."""
        s, pending = self.substeps, []
        ticks = np.flatnonzero(self.mocap_ticks)
        for back in range(self.latency_steps // s + 2, 0, -1):
            for j in ticks:
                deliver_at = self._global_step - back * s + j + 1 + self.latency_steps
                if deliver_at > self._global_step:
                    pending.append(_PendingMocap(deliver_at, np.zeros((self.n, 3)), np.tile([1.0, 0, 0, 0], (self.n, 1))))
        return pending

    # ------------------------------------------------------------------ state
    def _allocate(self, n: int) -> None:
        z3, z4 = np.zeros((n, 3)), np.zeros((n, 4))
        self.position_sp, self.velocity_sp, self.yaw_sp = z3.copy(), z3.copy(), np.zeros(n)
        self.attitude_sp, self.thrust_sp = z3.copy(), np.zeros(n)
        self.estimated_euler, self.measured_euler = z3.copy(), z3.copy()
        self.gyro, self.acc = z3.copy(), z3.copy()
        self.gyro_bias, self.acc_bias = z3.copy(), z3.copy()
        self.command = z4.copy()
        self.wake_state = z4.copy()
        self.collided = np.zeros(n, dtype=bool)
        self.effects = RotorEffects(np.ones((n, 4)), np.zeros((n, 4, 6)), z4.copy(), z3[:, 0].copy(),
                                    z3[:, 0].copy(), z3[:, 0].copy())
        self._sigma = np.zeros((n, 4))

    def _sense(self, indices: Sequence[int]) -> RotorEffects:
        """Ray effects of the given envs at their current state (forces a full forward pass)."""
        self.model.opt.disableflags &= ~_SENSOR_OFF
        readings, rotation, thrust = [], [], []
        for i in indices:
            d = self.datas[i]
            mujoco.mj_forward(self.model, d)
            readings.append(d.sensordata[self._ray_slice].copy())
            rotation.append(d.xmat[self.body_id].reshape(3, 3).copy())
            thrust.append(d.act * self.curve.max_thrust)
        return self.effects_model.evaluate(np.array(readings), np.array(rotation), np.array(thrust))

    def reset(self, i: int, position: np.ndarray, yaw: float, rng: np.random.Generator) -> None:
        """Put vehicle i at rest, hovering at ``position`` (m) with ``yaw`` (rad)."""
        model, d = self.model, self.datas[i]
        mujoco.mj_resetData(model, d)
        quat = quat_from_euler(np.array([0.0, 0.0, yaw]))
        d.qpos[:3], d.qpos[3:7] = position, quat
        d.act[:] = self.hover_thrust / self.curve.max_thrust
        effects = self._sense([i])
        for name in ("thrust_ratio", "wall_wrench", "intensity", "d_ground", "d_ceiling", "d_wall"):
            getattr(self.effects, name)[i] = getattr(effects, name)[0]
        self._sigma[i] = self.wake.sigma(effects.intensity[0])
        # trim: rotor thrusts that hold the weight and cancel the wall torque; the commands that,
        # times the IPE ratio, give them; integrators preloaded so the controllers keep them
        wall = effects.wall_wrench[0].sum(axis=0)
        body_torque = d.xmat[self.body_id].reshape(3, 3).T @ wall[3:]
        rotor_thrust = self.mixer(np.array([self.mass * GRAVITY]), -body_torque[None])[0]
        d.act[:] = rotor_thrust / self.curve.max_thrust
        commanded = d.act / effects.thrust_ratio[0]
        self.command[i] = self.curve.command(commanded)
        d.ctrl[:] = d.act
        total = commanded.sum() * self.curve.max_thrust
        trim = np.array([-wall[0] / self.mass, -wall[1] / self.mass, total / self.mass - GRAVITY])
        self.position_ctrl.reset(i, trim)
        self.attitude_ctrl.reset(i, -body_torque)
        self.ekf.reset(i, quat)
        self.observer.reset(i, position)
        self.position_sp[i], self.velocity_sp[i], self.yaw_sp[i] = position, 0.0, yaw
        self.attitude_sp[i], self.thrust_sp[i] = (0.0, 0.0, yaw), total
        self.estimated_euler[i] = self.measured_euler[i] = (0.0, 0.0, yaw)
        self.gyro_bias[i] = self.imu.gyro_bias * rng.standard_normal(3)
        self.acc_bias[i] = self.imu.acc_bias * rng.standard_normal(3)
        self.wake_state[i] = rng.standard_normal(4)  # start in the stationary distribution
        self.gyro[i] = self.gyro_bias[i]
        self.acc[i] = np.array([0.0, 0.0, GRAVITY]) + self.acc_bias[i]
        self.collided[i] = d.ncon > 0
        for pending in self._pending:  # measurements in flight now describe the reset pose
            pending.position[i], pending.quat[i] = position, quat

    # ------------------------------------------------------------------ step
    def step(self, rngs: Sequence[np.random.Generator], motor_command: np.ndarray | None = None) -> None:
        """Advance every vehicle one control step toward ``position_sp``/``velocity_sp``/``yaw_sp``,
        or hold ``motor_command`` (n, 4) in [0, 1] when given (the controllers are bypassed)."""
        n, model, datas, body = self.n, self.model, self.datas, self.body_id
        draws = np.stack([rng.standard_normal(self._draws) for rng in rngs])  # (n, draws)
        s = self.substeps
        gyro_noise = draws[:, : 3 * s].reshape(n, s, 3) * self.imu.gyro_noise
        wake_drive = draws[:, 3 * s : 7 * s].reshape(n, s, 4) * self.wake.drive
        acc_noise = draws[:, 7 * s : 7 * s + 3 * self._n_ekf].reshape(n, self._n_ekf, 3) * self.imu.acc_noise
        mocap_noise = draws[:, 7 * s + 3 * self._n_ekf :].reshape(n, self._n_mocap, 6)

        if motor_command is None:
            tilt = np.cos(self.estimated_euler[:, 0]) * np.cos(self.estimated_euler[:, 1])
            self.attitude_sp, self.thrust_sp = self.position_ctrl(
                self.observer.position, self.observer.velocity, self.position_sp, self.velocity_sp,
                self.estimated_euler[:, 2], self.yaw_sp, tilt,
            )
        else:
            self.command = np.clip(motor_command, 0.0, 1.0)
            fraction = self.curve.thrust_fraction(self.command)

        gyro_sum = np.zeros((n, 3))
        gyro_count = 0
        ekf_index = mocap_index = 0
        qvel = np.empty((n, 3))
        collided = np.zeros(n, dtype=bool)
        decay = self.wake.decay
        for j in range(s):
            ray_tick = bool(self.ray_ticks[j])
            if ray_tick:
                model.opt.disableflags &= ~_SENSOR_OFF
                readings = np.empty((n, self.scene.layout.n_values))
                rotation = np.empty((n, 9))
                thrust = np.empty((n, 4))
            else:
                model.opt.disableflags |= _SENSOR_OFF
            for i, d in enumerate(datas):
                mujoco.mj_step1(model, d)
                qvel[i] = d.qvel[3:6]  # free joint: body-frame angular velocity
                collided[i] |= d.ncon > 0
                if ray_tick:
                    readings[i] = d.sensordata[self._ray_slice]
                    rotation[i] = d.xmat[body]
                    thrust[i] = d.act
            self.gyro = qvel + self.gyro_bias + gyro_noise[:, j]
            gyro_sum += self.gyro
            gyro_count += 1
            if ray_tick:
                self.effects = self.effects_model.evaluate(readings, rotation.reshape(n, 3, 3), thrust * self.curve.max_thrust)
                self._sigma = self.wake.sigma(self.effects.intensity)
            if motor_command is None:
                torque = self.attitude_ctrl(self.attitude_sp, self.estimated_euler, self.gyro)
                rotor_thrust = self.mixer(self.thrust_sp, torque)
                fraction = rotor_thrust / self.curve.max_thrust
                self.command = self.curve.command(fraction)
            self.wake_state = decay * self.wake_state + wake_drive[:, j]
            gust = 1.0 + self._sigma * self.wake_state
            ctrl = fraction * self.effects.thrust_ratio * gust
            wrench = np.einsum("nr,nrk->nk", gust, self.effects.wall_wrench)
            for i, d in enumerate(datas):
                d.ctrl[:] = ctrl[i]
                d.xfrc_applied[body] = wrench[i]
                mujoco.mj_step2(model, d)

            self._global_step += 1
            if self.mocap_ticks[j]:
                self._sample_mocap(mocap_noise[:, mocap_index])
                mocap_index += 1
            if self.ekf_ticks[j]:
                self._estimate(gyro_sum / gyro_count, acc_noise[:, ekf_index])
                gyro_sum[:] = 0.0
                gyro_count = 0
                ekf_index += 1
        self.collided = collided

    def _sample_mocap(self, noise: np.ndarray) -> None:
        pose = np.array([d.qpos[:7] for d in self.datas])
        position = pose[:, :3] + self.mocap.position_noise * noise[:, :3]
        quat = quat_multiply(pose[:, 3:7], quat_from_rotvec(self.mocap.attitude_noise * noise[:, 3:]))
        self._pending.append(_PendingMocap(self._global_step + self.latency_steps, position, quat))

    def _estimate(self, gyro_mean: np.ndarray, acc_noise: np.ndarray) -> None:
        body = self.body_id
        # accelerometer: specific force at the centre of mass in the body frame
        rotation = np.array([d.xmat[body] for d in self.datas]).reshape(self.n, 3, 3)
        accel = np.array([d.qacc[:3] for d in self.datas])
        world_force = accel - self.model.opt.gravity
        self.acc = np.einsum("nji,nj->ni", rotation, world_force) + self.acc_bias + acc_noise
        self.ekf.predict(gyro_mean)
        self.observer.predict(self.acc, self.ekf.quat)
        due = [p for p in self._pending if p.deliver_at <= self._global_step]
        if due:
            latest = due[-1]
            self._pending = [p for p in self._pending if p.deliver_at > self._global_step]
            self.ekf.update(latest.quat)
            self.observer.update(latest.position)
            self.measured_euler = euler_from_quat(latest.quat)
        self.estimated_euler = euler_from_quat(self.ekf.quat)

    # ------------------------------------------------------------------ readouts
    @property
    def attitude_error(self) -> np.ndarray:
        """(n, 3) the paper's Theta_e: EKF roll, pitch, yaw minus the measured ones (rad)."""
        return wrap_angle(self.estimated_euler - self.measured_euler)

    def true_state(self, i: int) -> dict[str, np.ndarray]:
        d = self.datas[i]
        return {
            "position": d.qpos[:3].copy(),
            "velocity": d.qvel[:3].copy(),
            "attitude": euler_from_quat(d.qpos[3:7].copy()),
        }
