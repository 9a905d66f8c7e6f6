"""The hover trim of a reset: the attitude, rotor thrusts and controller integrators at which a
vehicle rests on its setpoint, so that a reset starts no transient of its own.

The vehicle holds its weight, the wall's force and torque and the nuisance effects' steady part (a
payload, a mismatched motor, the battery, a draft). A steady sideways push needs a lean, and the
wall's push grows with each rotor's thrust while the rays move with the tilt, so the trim is a fixed
point: sense, solve, and sense again at the solution until it stops moving (about seven passes near a
wall, one on open ground). The controllers then get the integrators at which, at rest on their
setpoints, they ask for exactly these thrusts: the position loop its integral
(:func:`ipe_gym.flight.control.trim_acceleration`), the rate loops the torque of the trimmed thrust
fractions in their own units, which a mismatched motor's gain and the IPE ratio scale before they
become thrust.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ipe_gym.flight.control import GRAVITY, tilt_against, trim_acceleration
from ipe_gym.flight.rotations import quat_from_euler
from ipe_gym.physics.effects import RotorEffects
from ipe_gym.physics.nuisance import fill_inputs, run_nuisances

if TYPE_CHECKING:
    from ipe_gym.sim import FlightSimulator

TRIM_PASSES = 20  # at most; the wall's fixed point settles to 1e-12 in about seven
TOLERANCE = 1e-12  # rad of tilt and fraction of max thrust: the fixed point has stopped moving


def trim_at_rest(sim: FlightSimulator, i: int, effects: RotorEffects, yaw: float) -> tuple[float, float, float]:
    """Trim vehicle i, sensed level with ``effects`` at its reset pose: its MuJoCo attitude, actuators
    and controls, its thrust fractions and commands, the simulator's effects rows and both controllers'
    integrators. Returns roll and pitch (rad) and the total commanded thrust (N)."""
    d, s = sim.datas[i], sim.state
    roll = pitch = 0.0
    for _ in range(TRIM_PASSES):
        wrench, gain = steady_wrench(sim, i, effects)
        body_torque = d.xmat[sim.body_id].reshape(3, 3).T @ wrench[3:]
        thrust = np.linalg.norm([wrench[0], wrench[1], sim.mass * GRAVITY - wrench[2]])
        act = sim.mixer(np.array([thrust]), -body_torque[None])[0] / sim.curve.max_thrust
        tilt = tilt_against(wrench[:3], sim.mass, yaw)
        leaned = max(abs(tilt[0] - roll), abs(tilt[1] - pitch)) > TOLERANCE
        if not leaned and np.max(np.abs(act - d.act)) < TOLERANCE:
            break
        d.act[:] = act
        if leaned:  # lean into the sideways push
            roll, pitch = tilt
            d.qpos[3:7] = quat_from_euler(np.array([roll, pitch, yaw]))
        effects = sim.sense(i)
        sim.record_effects(i, effects)
    else:  # out of passes: the gain of the pose sensed last
        _, gain = steady_wrench(sim, i, effects)
    s.fraction[i] = d.act / (effects.thrust_ratio[0] * gain)
    s.command[i] = sim.curve.command(s.fraction[i])
    d.ctrl[:] = d.act
    total = float(s.fraction[i].sum() * sim.curve.max_thrust)
    sim.position_ctrl.reset(i, trim_acceleration(total, sim.mass, roll, pitch, yaw))
    sim.attitude_ctrl.reset(i, sim.mixer.torque(s.fraction[i] * sim.curve.max_thrust))
    return roll, pitch, total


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
    """What vehicle i's nuisance effects do at its current state for these thrust fractions, with no
    random draw and without changing their state (a copy runs): the outputs block
    (:class:`ipe_gym.physics.nuisance.NuisanceIO`)."""
    io, p, s = sim.io, sim.params, sim.state
    inputs, outputs = np.zeros(io.n_inputs), np.zeros(io.n_outputs)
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
        s.nuisance_state[i].copy(),
        p.nuisance_state_start,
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
