"""The hover trim of a reset: the attitude, rotor thrusts, controller integrators and estimator
states at which a vehicle rests on its setpoint, so that a reset starts no transient of its own.

The vehicle holds its weight, the wall's force and torque and the nuisance effects' steady part (a
payload, a mismatched motor, the battery, a draft; not the wake's or a gust's fluctuation, which is
gone within a second: :meth:`ipe_gym.physics.nuisance.Nuisance.hold_steady`). A steady sideways push
needs a lean, and the wall's push grows with each rotor's thrust while the rays move with the tilt,
so the trim is a fixed point: sense, solve, and sense again at the solution until it stops moving
(about seven passes near a wall, one on open ground). The controllers then get the integrators at
which, at rest on their setpoints, they ask for exactly these thrusts: the position loop its integral
(:func:`ipe_gym.flight.control.trim_acceleration`), the rate loops the torque of the trimmed thrust
fractions in their own units, which a mismatched motor's gain and the IPE ratio scale before they
become thrust.

The IMU's per-episode biases are part of the rest state too, as on a vehicle that has been hovering
for a while. The attitude filter knows the gyro's bias, but the rate loops read the raw gyro, so
they rest only where the attitude loop asks for the bias as a rate: the attitude setpoint leads the
attitude by bias / kp (a few mrad; in yaw the vehicle rests that much short of the requested yaw).
The accelerometer's bias leaves the translation observer a steady position and velocity error
(:meth:`ipe_gym.flight.estimator.TranslationObserver.steady_error`): the vehicle rests where the
position estimate reads the setpoint, and the position loop's integral is the trimmed acceleration
plus kd times the velocity error, which the loop's damping term takes off again. Before these were
trimmed, a reset started a transient of about 2 mm rms from the biases and 4-5 mm rms (vertical)
from the wake's draw, over its first 1-2 s.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ipe_gym.flight.control import GRAVITY, tilt_against, trim_acceleration
from ipe_gym.flight.rotations import quat_from_euler, quat_rotate, wrap_angle
from ipe_gym.physics.effects import RotorEffects
from ipe_gym.physics.nuisance import fill_inputs, run_nuisances

if TYPE_CHECKING:
    from ipe_gym.sim import FlightSimulator

TRIM_PASSES = 20  # at most; the wall's fixed point settles to 1e-12 in about seven
TOLERANCE = 1e-12  # rad of tilt and fraction of max thrust: the fixed point has stopped moving


def trim_at_rest(sim: FlightSimulator, i: int, effects: RotorEffects, yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """Trim vehicle i, sensed level with ``effects`` at its reset pose: its MuJoCo attitude, actuators
    and controls, its thrust fractions and commands, the simulator's effects rows, both controllers'
    integrators and both estimators. Returns the attitude and the attitude setpoint (roll, pitch,
    yaw; rad); the total commanded thrust is ``sim.state.thrust_sp[i]``."""
    d, s = sim.datas[i], sim.state
    kp = sim.attitude_ctrl.gains[0]
    lead = np.divide(s.gyro_bias[i], kp, out=np.zeros(3), where=kp > 0)  # rad: bias / kp of the attitude loop
    rest_yaw = float(wrap_angle(np.array(yaw - lead[2])))  # in [-pi, pi), as the attitude channels are
    roll = pitch = 0.0
    setpoint_position = d.qpos[:3].copy()
    if np.any(s.gyro_bias[i]) or np.any(s.acc_bias[i]):  # the rest pose moves: sense it there
        place_at_rest(sim, i, setpoint_position, np.array([roll, pitch, rest_yaw]))
        effects = sim.sense(i)
        sim.record_effects(i, effects)
    for _ in range(TRIM_PASSES):
        wrench, gain = steady_wrench(sim, i, effects)
        body_torque = d.xmat[sim.body_id].reshape(3, 3).T @ wrench[3:]
        thrust = np.linalg.norm([wrench[0], wrench[1], sim.mass * GRAVITY - wrench[2]])
        act = sim.mixer(np.array([thrust]), -body_torque[None])[0] / sim.curve.max_thrust
        tilt = tilt_against(wrench[:3], sim.mass, rest_yaw)
        leaned = max(abs(tilt[0] - roll), abs(tilt[1] - pitch)) > TOLERANCE
        if not leaned and np.max(np.abs(act - d.act)) < TOLERANCE:
            break
        d.act[:] = act
        if leaned:  # lean into the sideways push
            roll, pitch = tilt
            place_at_rest(sim, i, setpoint_position, np.array([roll, pitch, rest_yaw]))
        effects = sim.sense(i)
        sim.record_effects(i, effects)
    else:  # out of passes: the gain of the pose sensed last
        _, gain = steady_wrench(sim, i, effects)
    s.fraction[i] = d.act / (effects.thrust_ratio[0] * gain)
    s.command[i] = sim.curve.command(s.fraction[i])
    d.ctrl[:] = d.act
    total = float(s.fraction[i].sum() * sim.curve.max_thrust)
    attitude = np.array([roll, pitch, rest_yaw])
    setpoint = np.array([roll + lead[0], pitch + lead[1], yaw])
    quat = d.qpos[3:7].copy()
    sim.ekf.reset(i, quat, s.gyro_bias[i])
    _, velocity_error = sim.observer.steady_error(quat_rotate(quat, s.acc_bias[i]))
    sim.observer.reset(i, setpoint_position, velocity_error)  # it reads the setpoint: no kp term
    command = trim_acceleration(total, sim.mass, attitude, setpoint)
    sim.position_ctrl.reset(i, command + sim.position_ctrl.gains[1] * velocity_error)
    sim.position_ctrl.acceleration[i] = command
    sim.attitude_ctrl.reset(i, sim.mixer.torque(s.fraction[i] * sim.curve.max_thrust))
    s.thrust_sp[i] = total
    return attitude, setpoint


def place_at_rest(sim: FlightSimulator, i: int, setpoint: np.ndarray, attitude: np.ndarray) -> None:
    """Pose vehicle i at ``attitude`` (rad) where its position estimate reads ``setpoint`` (m): the
    accelerometer's bias, turned into the world frame by that attitude, leaves the estimate off the
    truth (:meth:`ipe_gym.flight.estimator.TranslationObserver.steady_error`)."""
    d = sim.datas[i]
    d.qpos[3:7] = quat_from_euler(attitude)
    position_error, _ = sim.observer.steady_error(quat_rotate(d.qpos[3:7], sim.state.acc_bias[i]))
    d.qpos[:3] = setpoint - position_error


def steady_wrench(sim: FlightSimulator, i: int, effects: RotorEffects) -> tuple[np.ndarray, np.ndarray]:
    """The world-frame force and torque (6,) that the wall and the nuisance effects' steady part put on
    vehicle i at rest, and the effects' per-rotor thrust gain (rotors,)."""
    d, io = sim.datas[i], sim.io
    outputs = effects_now(sim, i, d.act / effects.thrust_ratio[0], d.act)
    gain = outputs[io.gain()]
    wrench = (gain[:, None] * effects.wall_wrench[0]).sum(axis=0)
    wrench[:3] += outputs[io.force()]
    wrench[3:] += outputs[io.torque()]
    return wrench, gain


def effects_now(sim: FlightSimulator, i: int, fraction: np.ndarray, actuator: np.ndarray) -> np.ndarray:
    """What vehicle i's nuisance effects do at the steady part of their current state for these thrust
    fractions, with no random draw and without changing their state (a copy runs): the outputs block
    (:class:`ipe_gym.physics.nuisance.NuisanceIO`)."""
    io, p, s = sim.io, sim.params, sim.state
    inputs, outputs = np.zeros(io.n_inputs), np.zeros(io.n_outputs)
    state, starts = s.nuisance_state[i].copy(), p.nuisance_state_start
    for e, effect in enumerate(sim.nuisances):
        effect.hold_steady(state[starts[e] : starts[e + 1]])
    fill_inputs(
        sim.n_rotors,
        np.ascontiguousarray(fraction, dtype=float),
        np.ascontiguousarray(actuator, dtype=float),
        s.intensity[i],
        sim.datas[i].xmat[sim.body_id],
        inputs,
    )
    run_nuisances(
        p.nuisance_kernels,
        sim.n_rotors,
        state,
        starts,
        p.nuisance,
        p.nuisance_param_start,
        np.zeros(sim.noise_draws),
        p.nuisance_noise_start,
        p.nuisance_noise_count,
        0,
        inputs,
        outputs,
    )
    return outputs
