"""n quadrotors flying in one scene: MuJoCo physics, IPE forces, sensors, estimator and controllers.

One compiled model is shared by n ``MjData`` (one per vehicle). A single env is the case n = 1; the
native vector env steps n vehicles in one call. Timing within one control step
(``control.position.rate_hz``, 20 Hz; physics 2 ms, so 25 substeps):

- position PID: once, at the start of the step (NumPy, batched over vehicles);
- attitude and rate PID, mixer, motor commands, nuisance effects (the wake, ...): every substep (500 Hz);
- rays (rangefinders) and IPE forces: ``proximity.ray_rate_hz`` (100 Hz); MuJoCo evaluates the
  sensors only on those substeps (the sensor stage is switched off on the others);
- EKF and translational observer prediction: ``estimator.rate_hz`` (100 Hz);
- motion capture: sampled at ``sensors.mocap.rate_hz`` (120 Hz), delivered ``latency`` later.

Every rate must be a whole multiple of the control rate, so all vehicles share one schedule.

The 500 Hz loop is compiled (numba). Each substep runs two compiled phases per vehicle: phase A,
between MuJoCo's position/velocity stages and its actuation (``mjcb_control``), reads the state,
casts the IPE effects on ray substeps, runs the attitude/rate loop, mixer and nuisance effects and writes
``ctrl`` and ``xfrc_applied``; phase B, after the integration, samples motion capture and runs the
estimator. Natively (:mod:`ipe_gym.mujoco_native`) phase A is MuJoCo's control callback and the
simulator steps each vehicle with ``mujoco.mj_step(model, data, substeps)``; phase B of substep j
then runs at the start of the callback of substep j + 1 (and after the last substep, from here),
when the state it reads (position, acceleration, the rotation phase A saved) is still that of the
end of substep j. The Python loop (``IPE_GYM_NATIVE=0``) calls ``mj_step1``, phase A,
``mj_step2`` and phase B in turn, with identical numbers.

The compiled phases are in :mod:`ipe_gym.sim_phases`. The state they work on, laid out in four
flat buffers and found through one context array, is in :mod:`ipe_gym.sim_state`; the parameter
buffers are filled from the simulator's components by :mod:`ipe_gym.sim_params`.
"""

from __future__ import annotations

import weakref
from collections.abc import Mapping, Sequence
from typing import Any

import mujoco
import numpy as np

from ipe_gym.components import validate_config
from ipe_gym.flight.control import GRAVITY, AttitudeRateController, Mixer, PositionConfig, PositionController
from ipe_gym.flight.estimator import AttitudeEKF, TranslationObserver
from ipe_gym.flight.rotations import qeuler, quat_from_euler
from ipe_gym.flight.sensors import make_imu_noise, make_mocap
from ipe_gym.mujoco_native import (
    USERDATA_MARKER,
    USERDATA_SIZE,
    control_callback_installed,
    keep_mujoco_timers,
    native_step_available,
    profiling_timer,
)
from ipe_gym.physics.effects import ProximityEffects, RotorEffects
from ipe_gym.physics.motors import make_thrust_curve, motor_config
from ipe_gym.physics.nuisance import NuisanceIO, VehicleContext, make_nuisances
from ipe_gym.scene import BuiltScene, arena_bounds, build_scene, place_obstacles
from ipe_gym.sim_params import pack_params
from ipe_gym.sim_phases import finish_control_steps, phase_a, phase_b, read_vehicles
from ipe_gym.sim_state import (
    C_RING,
    C_STEP,
    CTX_STEPPING,
    CTX_SUBSTEP,
    R_ATTITUDE,
    R_COLUMNS,
    R_FINITE,
    R_POSITION,
    R_VELOCITY,
    S_MOTOR_MODE,
    State,
    address_table,
    make_context,
    state_sizes,
    state_views,
)
from ipe_gym.sim_trim import trim_at_rest

# the RotorEffects fields the simulator keeps per vehicle, in the state buffers the kernels share
_EFFECT_FIELDS = ("thrust_ratio", "wall_wrench", "intensity", "distance")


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


_BAD_QACC = int(mujoco.mjtWarning.mjWARN_BADQACC)


def _unmark(datas: list[mujoco.MjData]) -> None:
    for d in datas:
        d.userdata[:USERDATA_SIZE] = 0.0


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
        control_hz = validate_config(PositionConfig, config["control"]["position"], "control.position").rate_hz
        substeps = 1.0 / (control_hz * self.timestep)
        if abs(substeps - round(substeps)) > 1e-6:
            raise ValueError(
                f"config key 'control.position.rate_hz' must divide the physics rate {1 / self.timestep:g} Hz"
            )
        self.substeps = int(round(substeps))
        self.control_dt = self.substeps * self.timestep
        ray_ticks = tick_substeps(
            config["proximity"]["ray_rate_hz"], control_hz, self.substeps, "proximity.ray_rate_hz"
        )
        ekf_ticks = tick_substeps(config["estimator"]["rate_hz"], control_hz, self.substeps, "estimator.rate_hz")
        noise_scale = config["noise_scale"]
        self.mocap = make_mocap(config["sensors"]["mocap"], noise_scale)
        mocap_ticks = tick_substeps(self.mocap.rate_hz, control_hz, self.substeps, "sensors.mocap.rate_hz")
        self.latency_steps = int(round(self.mocap.latency / self.timestep))
        self.imu = make_imu_noise(config["sensors"]["imu"], noise_scale)
        self.curve = make_thrust_curve(config["motor"])
        self.effects_model = ProximityEffects(config["proximity"], self.scene.layout)

        self.mass = float(model.body_subtreemass[body])
        self.inertia = model.body_inertia[body].copy()
        layout = self.scene.layout
        self.rotor_radius = layout.rotor_radius
        self.mixer = Mixer(layout.rotor_positions, self.scene.rotor_gear_yaw, self.curve.max_thrust)
        self.position_ctrl = PositionController(
            config["control"]["position"], self.mass, layout.n_rotors * self.curve.max_thrust, n
        )
        self.attitude_ctrl = AttitudeRateController(
            config["control"]["attitude"], config["control"]["rate"], self.inertia, n
        )
        self.ekf = AttitudeEKF(config["estimator"], n)
        self.observer = TranslationObserver(config["estimator"], 1.0 / self.mocap.rate_hz, n)
        self.hover_thrust = self.mixer(np.array([self.mass * GRAVITY]), np.zeros((1, 3)))[0]

        rotors = self.n_rotors = layout.n_rotors
        self.vehicle_context = VehicleContext(
            timestep=self.timestep,
            rotors=rotors,
            mass=self.mass,
            gravity=GRAVITY,
            motor_time_constant=motor_config(config["motor"]).time_constant,
            hover_fraction=float(np.mean(self.hover_thrust)) / self.curve.max_thrust,
        )
        self.nuisances = make_nuisances(config, noise_scale, self.vehicle_context)
        self.io = NuisanceIO(rotors)
        packed = pack_params(self, ray_ticks, ekf_ticks, mocap_ticks)
        self._params_f, self._params_i, self.params = packed.floats, packed.ints, packed.views
        self.noise_draws = packed.noise_draws  # standard normals per vehicle and control step
        self._nuisance_state_size = packed.nuisance_state_size
        self._check_ray_schedule()
        self.effects = RotorEffects.empty(n, rotors)
        self.state = self._allocate_state(n)
        self._addresses = address_table(
            self.datas, self.body_id, self.scene.ray_sensor_offset, self.scene.contact_sensor_offset
        )
        self._noise = np.zeros((n, self.noise_draws))
        self._noise_rows = list(self._noise)  # each vehicle's row, a view made once: a view per step cost ~1 us
        self._context, self._views_block = make_context(
            n,
            self._slots,
            self.substeps,
            rotors,
            (self._state_f, self._state_i),
            (self._params_f, self._params_i),
            self.params,
            self._addresses,
            self._noise,
            self.effects_model.kernels,
            self._nuisance_state_size,
        )
        self._context_address = int(self._context.ctypes.data)  # .ctypes costs microseconds per read
        self.arena = np.array(arena_bounds(config["scene"]))  # (2, 3) m, low and high: the readout flags leaving it
        self.readout = np.zeros((n, R_COLUMNS))  # see sim_state.R_*: refreshed by step and reset
        # live views of each vehicle's bad-acceleration warning count (MuJoCo resets such a vehicle)
        self._bad_qacc = [d.warning[_BAD_QACC] for d in self.datas]
        self.native = native_step_available()
        self._timer_pause = None if keep_mujoco_timers() else profiling_timer
        if self._timer_pause is not None:
            self._timer_pause.slot()  # look MuJoCo's pointer up now, not inside the first step
        if self.native:
            from ipe_gym.sim_callback import control_callback  # compiled once per machine, then cached

            self._callback = control_callback
            for i, d in enumerate(self.datas):
                self._mark(i, d)
            # data that outlive the simulator must not lead the callback to its freed context
            weakref.finalize(self, _unmark, list(self.datas))
        self.position_sp, self.velocity_sp, self.yaw_sp = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n)

    # ------------------------------------------------------------------ state
    def _allocate_state(self, n: int) -> State:
        # a sample waits latency_steps, then up to one EKF period until an EKF step consumes it
        sample_gap = np.diff(np.flatnonzero(self.params.mocap_ticks)).min(initial=self.substeps)
        ekf_gap = np.diff(np.flatnonzero(self.params.ekf_ticks)).max(initial=self.substeps)
        slots = (self.latency_steps + int(ekf_gap)) // max(1, int(sample_gap)) + 2
        n_float, n_int = state_sizes(n, slots, self.n_rotors, self._nuisance_state_size)
        self._state_f, self._state_i = np.zeros(n_float), np.zeros(n_int, dtype=np.int64)
        self._slots = slots
        state = state_views(self._state_f, self._state_i, n, slots, self.n_rotors, self._nuisance_state_size)
        # the controllers, estimators and effects keep working on the same memory as the kernels
        state.rate_integral[:], self.attitude_ctrl.integral = self.attitude_ctrl.integral, state.rate_integral
        state.ekf_quat[:], self.ekf.quat = self.ekf.quat, state.ekf_quat
        state.ekf_bias[:], self.ekf.bias = self.ekf.bias, state.ekf_bias
        state.ekf_cov[:], self.ekf.cov = self.ekf.cov, state.ekf_cov
        state.observer_position[:], self.observer.position = self.observer.position, state.observer_position
        state.observer_velocity[:], self.observer.velocity = self.observer.velocity, state.observer_velocity
        for name in _EFFECT_FIELDS:
            getattr(state, name)[:] = getattr(self.effects, name)
            setattr(self.effects, name, getattr(state, name))
        state.pending_deliver[:] = -1
        self._fill_steady_pending(state)
        return state

    def _fill_steady_pending(self, state: State) -> None:
        """The measurements in flight at a control-step boundary once the schedule has run for a
        while. Starting from this state (rather than an empty queue) makes every episode see the
        same measurement timing, whenever it is reset; ``reset`` fills its rows with the start pose."""
        s, now, slot = self.substeps, int(state.counters[0, C_STEP]), 0
        ticks = np.flatnonzero(self.params.mocap_ticks)
        for back in range(self.latency_steps // s + 2, 0, -1):
            for j in ticks:
                deliver = now - back * s + j + 1 + self.latency_steps
                if deliver > now:
                    state.pending_deliver[:, slot] = deliver
                    state.pending_pose[:, slot, 3] = 1.0
                    slot += 1
        state.counters[:, C_RING] = slot % state.pending_deliver.shape[1]

    def _check_ray_schedule(self) -> None:
        """The rays MuJoCo casts (their ``interval``, set by the scene) must be the ray ticks the kernels read."""
        rays = np.flatnonzero(self.model.sensor_type == int(mujoco.mjtSensor.mjSENS_RANGEFINDER))
        period = self.model.sensor_interval[rays, 0] / self.timestep if rays.size else np.ones(1)
        ticks = np.flatnonzero(self.params.ray_ticks)
        expected = max(1.0, float(np.round(period[0])))
        if not np.allclose(period, period[0]) or not np.array_equal(
            ticks, np.arange(expected - 1, self.substeps, expected)
        ):
            raise ValueError("the scene's rangefinder interval does not match 'proximity.ray_rate_hz'")

    def _mark(self, i: int, d: mujoco.MjData) -> None:
        """Tell the compiled callback that ``d`` is vehicle i of this simulator (mj_resetData clears it)."""
        if self.native:
            d.userdata[:USERDATA_SIZE] = (USERDATA_MARKER, float(self._context.ctypes.data), float(i))

    def reset(
        self,
        i: int,
        position: np.ndarray,
        yaw: float,
        rng: np.random.Generator,
        obstacle_offsets: np.ndarray | None = None,
        obstacle_yaws: np.ndarray | None = None,
    ) -> None:
        """Put vehicle i at rest, hovering at ``position`` (m) with ``yaw`` (rad) and leaning into any
        steady sideways push (:func:`ipe_gym.sim_trim.trim_at_rest`). With the IMU's biases it rests
        where its position estimate reads ``position`` (about 0.03 mm per standard deviation of the
        accelerometer's bias from it) and a few mrad short of ``yaw``, where the yaw loop's error
        balances the gyro's bias; the setpoints are ``position`` and ``yaw``. ``obstacle_offsets``
        (n_mocap, 3) m move and ``obstacle_yaws`` (n_mocap,) rad turn (about the world z axis) the
        scene's movable obstacles for this vehicle (default: neither)."""
        model, d, s = self.model, self.datas[i], self.state
        mujoco.mj_resetData(model, d)
        place_obstacles(d, obstacle_offsets, obstacle_yaws)
        quat = quat_from_euler(np.array([0.0, 0.0, yaw]))
        d.qpos[:3], d.qpos[3:7] = position, quat
        d.act[:] = self.hover_thrust / self.curve.max_thrust
        effects = self.sense(i)
        self.record_effects(i, effects)
        s.gyro_bias[i] = self.imu.gyro_bias * rng.standard_normal(3)
        s.acc_bias[i] = self.imu.acc_bias * rng.standard_normal(3)
        starts = self.params.nuisance_state_start
        for e, effect in enumerate(self.nuisances):  # in order: each may draw from rng
            effect.reset(s.nuisance_state[i, starts[e] : starts[e + 1]], rng)
        attitude, s.attitude_sp[i] = trim_at_rest(self, i, effects, yaw)
        quat = d.qpos[3:7].copy()
        self.position_sp[i], self.velocity_sp[i], self.yaw_sp[i] = position, 0.0, yaw
        s.estimated_euler[i] = s.measured_euler[i] = attitude
        s.nuisance_outputs[i] = self.io.neutral_outputs()
        s.gyro[i] = s.gyro_bias[i]
        s.gyro_sum[i] = 0.0
        s.acc[i] = d.xmat[self.body_id].reshape(3, 3).T @ np.array([0.0, 0.0, GRAVITY]) + s.acc_bias[i]
        s.collided[i] = d.ncon > 0
        s.pending_pose[i, :, :3] = d.qpos[:3]  # measurements in flight now describe the reset pose
        s.pending_pose[i, :, 3:] = quat
        self._mark(i, d)
        read_vehicles(self._addresses, self.model.nq, self.arena, self.readout)

    def record_effects(self, i: int, effects: RotorEffects) -> None:
        """Keep one vehicle's sensed ``effects`` (a batch of one) as vehicle i's row of the simulator's own."""
        for name in _EFFECT_FIELDS:
            getattr(self.effects, name)[i] = getattr(effects, name)[0]

    def sense(self, i: int) -> RotorEffects:
        """Ray effects of vehicle i at its current state (forces a full forward pass, rays included)."""
        d, model = self.datas[i], self.model
        interval = model.sensor_interval.copy()
        model.sensor_interval[:] = 0.0  # cast every ray now, whatever their period
        try:
            mujoco.mj_forward(model, d)
        finally:
            model.sensor_interval[:] = interval
        readings = d.sensordata[self.scene.ray_sensor_offset :][None, : self.scene.layout.n_values]
        return self.effects_model.evaluate(
            readings, d.xmat[self.body_id].reshape(1, 3, 3), (d.act * self.curve.max_thrust)[None]
        )

    # ------------------------------------------------------------------ step
    def step(
        self,
        rngs: Sequence[np.random.Generator],
        motor_command: np.ndarray | None = None,
        active: np.ndarray | None = None,
    ) -> None:
        """Advance every vehicle one control step toward ``position_sp``/``velocity_sp``/``yaw_sp``,
        or hold ``motor_command`` (n, rotors) in [0, 1] when given (the controllers are bypassed).

        Vehicles where ``active`` (n,) is False draw no random numbers (their step is about to be
        discarded by a reset), so each vehicle's stream matches a single env's. A MuJoCo engine
        error raises ``mujoco.FatalError`` on either path."""
        s, p, noise = self.state, self.params, self._noise
        for i, rng in enumerate(rngs):
            if active is None or active[i]:
                rng.standard_normal(out=self._noise_rows[i])  # the same draws as standard_normal(size), in place
            else:
                noise[i] = 0.0
        if motor_command is None:
            p.settings[S_MOTOR_MODE] = 0
            self.position_ctrl(
                self.observer.position,
                self.observer.velocity,
                self.position_sp,
                self.velocity_sp,
                s.estimated_euler,
                self.yaw_sp,
                s.attitude_sp,
                s.thrust_sp,
            )
        else:
            p.settings[S_MOTOR_MODE] = 1
            s.command[:] = np.clip(motor_command, 0.0, 1.0)
            s.fraction[:] = self.curve.thrust_fraction(s.command)
        s.collided[:] = 0
        timer = self._timer_pause  # MuJoCo's stage timers cost 5-10 % of the step (ipe_gym.mujoco_native)
        if timer is not None:
            timer.pause()
        try:
            if self.native:
                self._native_control_step()
            else:
                self._python_control_step()
        finally:
            if timer is not None:
                timer.resume()
        self._check_finite()

    def _native_control_step(self) -> None:
        """Each vehicle's 25 substeps in one ``mj_step``; the compiled callback runs the phases."""
        if mujoco.get_mjcb_control() is not self._callback.ctypes:  # someone else's is installed
            with control_callback_installed(self._callback):
                self._step_vehicles()
        else:
            self._step_vehicles()

    def _step_vehicles(self) -> None:
        model, context = self.model, self._context
        context[CTX_STEPPING] = 1
        try:
            for d in self.datas:
                context[CTX_SUBSTEP] = 0
                mujoco.mj_step(model, d, nstep=self.substeps)
            finish_control_steps(self._context_address, model.nq, self.arena, self.readout)
        finally:  # after an engine error the step is lost: the env must be reset
            context[CTX_STEPPING] = context[CTX_SUBSTEP] = 0

    def _python_control_step(self) -> None:
        s, p, model, noise = self.state, self.params, self.model, self._noise
        kernels = self.effects_model.kernels
        for j in range(self.substeps):
            for i, d in enumerate(self.datas):
                mujoco.mj_step1(model, d)
                phase_a(*kernels, i, j, self._addresses, noise, s, p)
                mujoco.mj_step2(model, d)
                phase_b(i, j, self._addresses, noise, s, p)
        read_vehicles(self._addresses, model.nq, self.arena, self.readout)

    def _check_finite(self) -> None:
        finite = self.readout[:, R_FINITE]
        for i, warning in enumerate(self._bad_qacc):
            if warning.number > 0 or finite[i] == 0.0:
                raise RuntimeError(
                    f"vehicle {i}: the simulation became unstable (non-finite state at t = {self.datas[i].time:.3f} s)"
                )

    # ------------------------------------------------------------------ readouts
    def true_states(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(n, 3) each: every vehicle's true position, velocity and attitude (as ``true_state``), new arrays."""
        read_vehicles(self._addresses, self.model.nq, self.arena, self.readout)
        r = self.readout
        return (
            r[:, R_POSITION : R_POSITION + 3].copy(),
            r[:, R_VELOCITY : R_VELOCITY + 3].copy(),
            r[:, R_ATTITUDE : R_ATTITUDE + 3].copy(),
        )

    def true_state(self, i: int) -> dict[str, np.ndarray]:
        d = self.datas[i]
        quat = d.qpos[3:7].copy()
        return {
            "position": d.qpos[:3].copy(),
            "velocity": d.qvel[:3].copy(),
            "attitude": np.array(qeuler(quat[0], quat[1], quat[2], quat[3])),
        }
