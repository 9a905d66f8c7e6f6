"""The compiled phases' parameters, filled once from a simulator's components.

:class:`~ipe_gym.sim.FlightSimulator` builds the vehicle's components (motor curve, mixer,
controllers, estimator, sensors, proximity effects, nuisance effects). The compiled substep
reads none of those objects: it reads one float and one integer buffer laid out by
:func:`ipe_gym.sim_state.params_views`. :func:`pack_params` is the one place that copies each
component's numbers into that layout, and the one place that lays out the standard normals a
vehicle draws per control step.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ipe_gym.physics.nuisance import NuisanceLayout
from ipe_gym.sim_state import S_LATENCY, S_MOTOR_MODE, S_N_VALUES, Params, fill_scalars, params_sizes, params_views

if TYPE_CHECKING:
    from ipe_gym.sim import FlightSimulator


@dataclass(frozen=True)
class PackedParams:
    floats: np.ndarray  # the float buffer behind ``views``
    ints: np.ndarray  # the integer buffer behind ``views``
    views: Params  # named views into the two buffers
    noise_draws: int  # standard normals per vehicle and control step
    nuisance_state_size: int  # floats of nuisance-effect state per vehicle


def pack_params(
    sim: FlightSimulator, ray_ticks: np.ndarray, ekf_ticks: np.ndarray, mocap_ticks: np.ndarray
) -> PackedParams:
    """The parameter buffers of ``sim``'s components, with the substep schedule given as ticks
    (1 on the substeps where rays are cast, the EKF steps, motion capture samples)."""
    substeps, rotors, geometry = sim.substeps, sim.n_rotors, sim.effects_model
    # draws per vehicle and control step: gyro (3) each substep, then the nuisance effects',
    # accelerometer (3) each EKF step, motion-capture position and attitude (6) each sample
    nuisance = NuisanceLayout.of(sim.nuisances, substeps, first_draw=3 * substeps)
    n_ekf, n_mocap = int(ekf_ticks.sum()), int(mocap_ticks.sum())
    nuisance_end = 3 * substeps + nuisance.draws(substeps)
    sizes = (
        substeps,
        geometry.geometry.size,
        geometry.ground_params.size,
        geometry.ceiling_params.size,
        geometry.wall_params.size,
        rotors,
        len(sim.nuisances),
        nuisance.params.size,
    )
    n_float, n_int = params_sizes(*sizes)
    floats, ints = np.zeros(n_float), np.zeros(n_int, dtype=np.int64)
    p = params_views(floats, ints, *sizes)
    fill_scalars(
        p.scalars,
        rate_limit=sim.attitude_ctrl.integral_limit,
        dt=sim.timestep,
        max_thrust=sim.curve.max_thrust,
        exponent=sim.curve.exponent,
        gyro_noise=sim.imu.gyro_noise,
        acc_noise=sim.imu.acc_noise,
        mocap_position_noise=sim.mocap.position_noise,
        mocap_attitude_noise=sim.mocap.attitude_noise,
        ekf_dt=sim.ekf.dt,
        measurement_var=sim.ekf.measurement_var,
        observer_kp=sim.observer.position_gain,
        observer_kv=sim.observer.velocity_gain,
    )
    p.settings[S_LATENCY], p.settings[S_MOTOR_MODE], p.settings[S_N_VALUES] = (
        sim.latency_steps,
        0,
        sim.scene.layout.n_values,
    )
    p.gains[:], p.inverse_t[:] = sim.attitude_ctrl.gains, sim.mixer.inverse_t
    p.geometry[:], p.ground[:] = geometry.geometry, geometry.ground_params
    p.ceiling[:], p.wall[:] = geometry.ceiling_params, geometry.wall_params
    p.ekf_process[:], p.gravity[:] = sim.ekf.process, sim.model.opt.gravity
    p.ray_ticks[:], p.ekf_ticks[:], p.mocap_ticks[:] = ray_ticks, ekf_ticks, mocap_ticks
    p.ekf_index[:], p.mocap_index[:] = np.cumsum(ekf_ticks) - 1, np.cumsum(mocap_ticks) - 1
    p.noise_offsets[:] = [0, 3 * substeps, nuisance_end, nuisance_end + 3 * n_ekf]
    p.nuisance[:], p.nuisance_kernels[:] = nuisance.params, nuisance.kernels
    p.nuisance_param_start[:], p.nuisance_state_start[:] = nuisance.param_start, nuisance.state_start
    p.nuisance_noise_start[:], p.nuisance_noise_count[:] = nuisance.noise_start, nuisance.noise_count
    noise_draws = nuisance_end + n_ekf * 3 + n_mocap * 6
    return PackedParams(floats, ints, p, noise_draws, nuisance.state_size)
