"""Crazyflie-style cascaded control, batched over envs.

Position PID (``control.position.rate_hz``, 20 Hz) -> attitude and thrust setpoint
[phi_d, theta_d, psi_d, T_d]; attitude P and body-rate PI (500 Hz, every physics step) -> torque;
mixer -> per-rotor thrust -> command u = curve^-1(T_i / T_max). Gains are in physical units: the
position loop outputs an acceleration (gains 1/s^2, 1/s, 1/s^3), the rate loop an angular
acceleration that is multiplied by the inertia.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ipe_gym.components import ComponentConfig, NonNegative, Positive, validate_config
from ipe_gym.flight.rotations import wrap
from ipe_gym.kernels import kernel

GRAVITY = 9.81


def _clip(x: np.ndarray, low: np.ndarray | float, high: np.ndarray | float) -> np.ndarray:
    # np.clip costs several microseconds a call on small arrays; two ufuncs cost under one
    return np.minimum(np.maximum(x, low), high)


Gains3 = tuple[NonNegative, NonNegative, NonNegative]  # x, y, z (or roll, pitch, yaw)


class PositionConfig(ComponentConfig):
    """``control.position``: see the vehicle base YAML for units."""

    rate_hz: Positive
    kp: Gains3  # 1/s^2
    kd: Gains3  # 1/s
    ki: Gains3  # 1/s^3
    integral_limit: NonNegative  # m/s^2
    max_tilt: Positive  # rad


class AttitudeConfig(ComponentConfig):
    """``control.attitude``."""

    kp: Gains3  # 1/s
    max_rate: tuple[Positive, Positive, Positive]  # rad/s


class RateConfig(ComponentConfig):
    """``control.rate``."""

    kp: Gains3  # 1/s
    ki: Gains3  # 1/s^2
    integral_limit: NonNegative  # rad/s


@kernel
def position_control(
    position,
    velocity,
    position_sp,
    velocity_sp,
    attitude,
    yaw_sp,
    gains,
    limits,
    integral,
    attitude_sp,
    thrust_sp,
    acceleration_sp,
):
    """Outer loop for n vehicles: estimated position, velocity and attitude (roll, pitch, yaw)
    -> [phi_d, theta_d, psi_d] (n, 3) and T_d (n,) in N.

    gains rows: kp, kd, ki (each 3,); limits = [integral limit (m/s^2), max tilt (rad), mass (kg),
    max total thrust (N), dt (s)]. ``integral`` (n, 3) is the integral term's acceleration;
    ``acceleration_sp`` (n, 3) receives the commanded acceleration (world frame, m/s^2, gravity excluded).
    """
    limit, max_tilt, mass, max_total, dt = limits[0], limits[1], limits[2], limits[3], limits[4]
    for i in range(position.shape[0]):
        accel = acceleration_sp[i]
        for k in range(3):
            error = position_sp[i, k] - position[i, k]
            integral[i, k] = min(max(integral[i, k] + gains[2, k] * error * dt, -limit), limit)
            accel[k] = gains[0, k] * error + gains[1, k] * (velocity_sp[i, k] - velocity[i, k]) + integral[i, k]
        lift = max(GRAVITY + accel[2], 0.1 * GRAVITY)
        tilt_cosine = np.cos(attitude[i, 0]) * np.cos(attitude[i, 1])
        thrust_sp[i] = min(max(mass * lift / max(tilt_cosine, 0.5), 0.0), max_total)
        c, s = np.cos(attitude[i, 2]), np.sin(attitude[i, 2])
        forward = c * accel[0] + s * accel[1]
        left = -s * accel[0] + c * accel[1]
        attitude_sp[i, 1] = min(max(np.arctan2(forward, lift), -max_tilt), max_tilt)
        attitude_sp[i, 0] = min(max(np.arctan2(-left, np.hypot(forward, lift)), -max_tilt), max_tilt)
        attitude_sp[i, 2] = yaw_sp[i]


def tilt_against(force: np.ndarray, mass: float, yaw: float) -> tuple[float, float]:
    """Roll and pitch (rad) at which the rotors' common thrust holds the weight and the steady
    external ``force`` (world frame, N): the thrust points along m g z - force."""
    c, s = np.cos(yaw), np.sin(yaw)
    forward, left = -(c * force[0] + s * force[1]), -(-s * force[0] + c * force[1])
    lift = mass * GRAVITY - force[2]
    pitch = float(np.arctan2(forward, lift))
    return float(np.arctan2(-left, np.hypot(forward, lift))), pitch


def trim_acceleration(total: float, mass: float, attitude: np.ndarray, setpoint: np.ndarray) -> np.ndarray:
    """The acceleration (world frame, m/s^2) that the position loop must command for it to ask for
    ``total`` (N) and the attitude ``setpoint`` (roll, pitch, yaw; rad) while its estimate of the
    attitude is ``attitude`` (rad): :func:`position_control` solved backwards. At rest on its
    setpoint with exact estimates, it is the loop's integral. The two attitudes differ when the
    gyro has a bias (:func:`ipe_gym.sim_trim.trim_at_rest`)."""
    lift = total * np.cos(attitude[0]) * np.cos(attitude[1]) / mass
    forward = lift * np.tan(setpoint[1])
    left = -np.tan(setpoint[0]) * np.hypot(forward, lift)
    c, s = np.cos(attitude[2]), np.sin(attitude[2])
    return np.array([c * forward - s * left, s * forward + c * left, lift - GRAVITY])


class PositionController:
    """Outer loop at ``control.position.rate_hz``; state: ``integral`` (n, 3), m/s^2. ``acceleration``
    (n, 3), m/s^2, is the last commanded acceleration (world frame, without gravity): the flight
    stack knows it, so an estimator may read it to tell its own manoeuvres from a surface's push."""

    def __init__(self, cfg: Mapping[str, Any], mass: float, max_total_thrust: float, n: int):
        c = validate_config(PositionConfig, cfg, "control.position")
        self.gains = np.array([c.kp, c.kd, c.ki], dtype=float)
        self.integral_limit, self.max_tilt, self.dt = c.integral_limit, c.max_tilt, 1.0 / c.rate_hz
        self.limits = np.array([self.integral_limit, self.max_tilt, mass, max_total_thrust, self.dt])
        self.integral = np.zeros((n, 3))
        self.acceleration = np.zeros((n, 3))

    def reset(self, index: int, trim_acceleration: np.ndarray | None = None) -> None:
        """Zero the integrators of env ``index``, or preload them with ``trim_acceleration`` (m/s^2):
        at rest on the setpoint, with a velocity estimate of zero, the command is the integral term
        alone (a reset with a biased velocity estimate adds kd times its error; :mod:`ipe_gym.sim_trim`)."""
        self.integral[index] = (
            0.0 if trim_acceleration is None else _clip(trim_acceleration, -self.integral_limit, self.integral_limit)
        )
        self.acceleration[index] = self.integral[index]

    def __call__(
        self,
        position: np.ndarray,
        velocity: np.ndarray,
        position_sp: np.ndarray,
        velocity_sp: np.ndarray,
        attitude: np.ndarray,
        yaw_sp: np.ndarray,
        attitude_sp: np.ndarray,
        thrust_sp: np.ndarray,
    ) -> None:
        """Write the attitude setpoint (n, 3) and total thrust (n,) into the given arrays."""
        position_control(
            position,
            velocity,
            position_sp,
            velocity_sp,
            attitude,
            yaw_sp,
            self.gains,
            self.limits,
            self.integral,
            attitude_sp,
            thrust_sp,
            self.acceleration,
        )


@kernel
def attitude_rate_torque(attitude_sp, attitude, gyro, integral, gains, integral_limit, dt, torque):
    """One vehicle, one physics step: Euler-angle error -> body-rate setpoint -> torque (N m).

    gains rows: attitude kp, max rate, rate kp, rate ki, inertia (each 3,). ``integral`` is updated.
    """
    for k in range(3):
        rate_sp = min(max(gains[0, k] * wrap(attitude_sp[k] - attitude[k]), -gains[1, k]), gains[1, k])
        error = rate_sp - gyro[k]
        integral[k] = min(max(integral[k] + error * dt, -integral_limit), integral_limit)
        torque[k] = gains[4, k] * (gains[2, k] * error + gains[3, k] * integral[k])


@kernel
def mix(thrust, torque, inverse_t, max_thrust, rotor):
    """Total thrust (N) and body torques (3,) -> rotor thrusts (rotors,) clipped to [0, max_thrust]."""
    for r in range(rotor.shape[0]):
        f = (
            thrust * inverse_t[0, r]
            + torque[0] * inverse_t[1, r]
            + torque[1] * inverse_t[2, r]
            + torque[2] * inverse_t[3, r]
        )
        rotor[r] = min(max(f, 0.0), max_thrust)


class AttitudeRateController:
    """Inner loops at the physics rate: Euler-angle error -> body-rate setpoint -> torque (N m).

    ``gains`` (5, 3) and ``integral`` (n, 3) are what the compiled :func:`attitude_rate_torque` uses.
    """

    def __init__(self, attitude: Mapping[str, Any], rate: Mapping[str, Any], inertia: np.ndarray, n: int):
        a = validate_config(AttitudeConfig, attitude, "control.attitude")
        r = validate_config(RateConfig, rate, "control.rate")
        self.gains = np.vstack([a.kp, a.max_rate, r.kp, r.ki, np.asarray(inertia, dtype=float)])
        self.integral_limit = r.integral_limit
        self.inertia = np.asarray(inertia, dtype=float)
        self.integral = np.zeros((n, 3))

    def reset(self, index: int, trim_torque: np.ndarray | None = None) -> None:
        """Zero the rate integrators, or preload them to produce ``trim_torque`` (body frame, N m)."""
        self.integral[index] = 0.0
        if trim_torque is not None:
            gain = self.inertia * self.gains[3]
            preload = np.divide(trim_torque, gain, out=np.zeros(3), where=gain > 0)
            self.integral[index] = _clip(preload, -self.integral_limit, self.integral_limit)


class Mixer:
    """Total thrust and body torques -> per-rotor thrust (N), from the rotor geometry.

    With rotor i at body (x_i, y_i) and yaw torque k_i per newton: T = sum f_i, tau_x = sum y_i f_i,
    tau_y = -sum x_i f_i, tau_z = sum k_i f_i. Rotor thrusts are clipped to [0, max_thrust]. With
    more than four rotors the allocation is the least-norm one (the pseudo-inverse).
    """

    def __init__(self, rotor_positions: np.ndarray, gear_yaw: np.ndarray, max_thrust: float):
        allocation = np.vstack([np.ones(len(gear_yaw)), rotor_positions[:, 1], -rotor_positions[:, 0], gear_yaw])
        if allocation.shape[1] < 4 or np.linalg.matrix_rank(allocation) < 4:
            raise ValueError(
                f"the rotor layout cannot produce thrust and all three torques independently "
                f"({allocation.shape[1]} rotors, allocation rank {np.linalg.matrix_rank(allocation)})"
            )
        inverse = np.linalg.inv(allocation) if allocation.shape[1] == 4 else np.linalg.pinv(allocation)
        self.allocation = allocation  # (4, rotors), rows: f -> [T, tau_x, tau_y, tau_z]
        self.inverse_t = np.ascontiguousarray(inverse.T)  # (4, rotors), rows: [T, tau_x, tau_y, tau_z] -> f
        self.max_thrust = max_thrust

    def __call__(self, thrust: np.ndarray, torque: np.ndarray) -> np.ndarray:
        rotor = np.empty((thrust.shape[0], self.inverse_t.shape[1]))
        for i in range(thrust.shape[0]):
            mix(
                float(thrust[i]),
                np.ascontiguousarray(torque[i], dtype=float),
                self.inverse_t,
                self.max_thrust,
                rotor[i],
            )
        return rotor

    def torque(self, rotor: np.ndarray) -> np.ndarray:
        """The body torques (3,), N m, that rotor thrusts (rotors,), N, produce: the inverse of the mix
        for thrusts inside [0, max_thrust] (for more than four rotors, of the least-norm ones)."""
        return self.allocation[1:] @ np.asarray(rotor, dtype=float)
