"""Crazyflie-style cascaded control, batched over envs.

Position PID (``control.position.rate_hz``, 20 Hz) -> attitude and thrust setpoint
[phi_d, theta_d, psi_d, T_d]; attitude P and body-rate PI (500 Hz, every physics step) -> torque;
mixer -> per-rotor thrust -> command u = curve^-1(T_i / T_max). Gains are in physical units: the
position loop outputs an acceleration (gains 1/s^2, 1/s, 1/s^3), the rate loop an angular
acceleration that is multiplied by the inertia.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from ipe_gym.config import positive
from ipe_gym.flight.rotations import wrap_angle

GRAVITY = 9.81


def _clip(x: np.ndarray, low: np.ndarray | float, high: np.ndarray | float) -> np.ndarray:
    # np.clip costs several microseconds a call on small arrays; two ufuncs cost under one
    return np.minimum(np.maximum(x, low), high)


def _vector(section: Mapping[str, Any], key: str, prefix: str, allow_zero: bool = True) -> np.ndarray:
    values = section.get(key)
    if not isinstance(values, (list, tuple)) or len(values) != 3:
        raise ValueError(f"config key '{prefix}.{key}' must be a list of 3 numbers, got {values!r}")
    return np.array([positive(v, f"{prefix}.{key}", allow_zero=allow_zero) for v in values])


class PositionController:
    """Outer loop: position and velocity estimates -> [phi_d, theta_d, psi_d] and total thrust T_d (N)."""

    def __init__(self, cfg: Mapping[str, Any], mass: float, max_total_thrust: float, n: int):
        self.kp = _vector(cfg, "kp", "control.position")
        self.kd = _vector(cfg, "kd", "control.position")
        self.ki = _vector(cfg, "ki", "control.position")
        self.integral_limit = positive(cfg["integral_limit"], "control.position.integral_limit", allow_zero=True)
        self.max_tilt = positive(cfg["max_tilt"], "control.position.max_tilt")
        self.dt = 1.0 / positive(cfg["rate_hz"], "control.position.rate_hz")
        self.mass = mass
        self.max_total_thrust = max_total_thrust
        self.integral = np.zeros((n, 3))  # m/s^2, the integral term's acceleration

    def reset(self, index: np.ndarray | slice, trim_acceleration: np.ndarray | None = None) -> None:
        """Zero the integrators of the given envs, or preload them with ``trim_acceleration`` (m/s^2)."""
        self.integral[index] = 0.0 if trim_acceleration is None else _clip(
            trim_acceleration, -self.integral_limit, self.integral_limit)

    def __call__(self, position: np.ndarray, velocity: np.ndarray, position_sp: np.ndarray,
                 velocity_sp: np.ndarray, yaw: np.ndarray, yaw_sp: np.ndarray, tilt_cosine: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        error = position_sp - position
        self.integral = _clip(self.integral + self.ki * error * self.dt, -self.integral_limit, self.integral_limit)
        accel = self.kp * error + self.kd * (velocity_sp - velocity) + self.integral
        lift = np.maximum(GRAVITY + accel[:, 2], 0.1 * GRAVITY)
        thrust = _clip(self.mass * lift / np.maximum(tilt_cosine, 0.5), 0.0, self.max_total_thrust)
        c, s = np.cos(yaw), np.sin(yaw)
        forward = c * accel[:, 0] + s * accel[:, 1]
        left = -s * accel[:, 0] + c * accel[:, 1]
        pitch = _clip(np.arctan2(forward, lift), -self.max_tilt, self.max_tilt)
        roll = _clip(np.arctan2(-left, np.hypot(forward, lift)), -self.max_tilt, self.max_tilt)
        attitude_sp = np.empty((roll.shape[0], 3))
        attitude_sp[:, 0], attitude_sp[:, 1], attitude_sp[:, 2] = roll, pitch, yaw_sp
        return attitude_sp, thrust


class AttitudeRateController:
    """Inner loops at the physics rate: Euler-angle error -> body-rate setpoint -> torque (N m)."""

    def __init__(self, attitude: Mapping[str, Any], rate: Mapping[str, Any], inertia: np.ndarray, dt: float, n: int):
        self.kp_attitude = _vector(attitude, "kp", "control.attitude")
        self.max_rate = _vector(attitude, "max_rate", "control.attitude", allow_zero=False)
        self.kp_rate = _vector(rate, "kp", "control.rate")
        self.ki_rate = _vector(rate, "ki", "control.rate")
        self.integral_limit = positive(rate["integral_limit"], "control.rate.integral_limit", allow_zero=True)
        self.inertia = np.asarray(inertia, dtype=float)
        self.dt = dt
        self.integral = np.zeros((n, 3))

    def reset(self, index: np.ndarray | slice, trim_torque: np.ndarray | None = None) -> None:
        """Zero the rate integrators, or preload them to produce ``trim_torque`` (body frame, N m)."""
        self.integral[index] = 0.0
        if trim_torque is not None:
            gain = self.inertia * self.ki_rate
            preload = np.divide(trim_torque, gain, out=np.zeros(3), where=gain > 0)
            self.integral[index] = _clip(preload, -self.integral_limit, self.integral_limit)

    def __call__(self, attitude_sp: np.ndarray, attitude: np.ndarray, gyro: np.ndarray) -> np.ndarray:
        error = wrap_angle(attitude_sp - attitude)
        rate_sp = _clip(self.kp_attitude * error, -self.max_rate, self.max_rate)
        rate_error = rate_sp - gyro
        self.integral = _clip(self.integral + rate_error * self.dt, -self.integral_limit, self.integral_limit)
        return self.inertia * (self.kp_rate * rate_error + self.ki_rate * self.integral)


class Mixer:
    """Total thrust and body torques -> per-rotor thrust (N), from the rotor geometry.

    With rotor i at body (x_i, y_i) and yaw torque k_i per newton: T = sum f_i, tau_x = sum y_i f_i,
    tau_y = -sum x_i f_i, tau_z = sum k_i f_i. Rotor thrusts are clipped to [0, max_thrust].
    """

    def __init__(self, rotor_positions: np.ndarray, gear_yaw: np.ndarray, max_thrust: float):
        allocation = np.vstack([np.ones(len(gear_yaw)), rotor_positions[:, 1], -rotor_positions[:, 0], gear_yaw])
        self.inverse_t = np.linalg.inv(allocation).T  # rows: [T, tau_x, tau_y, tau_z] -> f
        self.max_thrust = max_thrust

    def __call__(self, thrust: np.ndarray, torque: np.ndarray) -> np.ndarray:
        rotor = thrust[:, None] * self.inverse_t[0] + torque @ self.inverse_t[1:]
        return _clip(rotor, 0.0, self.max_thrust)
