"""State estimation: an attitude EKF and a translational observer, with compiled per-vehicle kernels.

AttitudeEKF: multiplicative EKF (error state: small rotation dtheta and gyro bias, 6 states) that
predicts with the gyro at ``estimator.rate_hz`` (the Crazyflie's filter predicts at 100 Hz) and
corrects with motion-capture attitude. The paper's attitude error Theta_e is this filter's Euler
angles minus the measured (motion-capture) ones.

TranslationObserver: position and velocity from the accelerometer (rotated by the EKF attitude)
corrected by motion-capture position with fixed gains: a critically damped observer of bandwidth
``estimator.translation_bandwidth``, the steady state of a constant-velocity Kalman filter.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ipe_gym.components import ComponentConfig, NonNegative, Positive, validate_config
from ipe_gym.flight.rotations import qexp, qmul
from ipe_gym.kernels import kernel

GRAVITY_Z = -9.81


class EstimatorConfig(ComponentConfig):
    """``estimator``: see the vehicle base YAML for units and sources."""

    rate_hz: Positive  # EKF prediction rate
    gyro_noise: Positive  # rad/s, process noise of the attitude error state
    bias_random_walk: NonNegative  # rad/s/sqrt(s)
    attitude_measurement_noise: Positive  # rad
    initial_attitude_std: Positive  # rad
    initial_bias_std: Positive  # rad/s
    translation_bandwidth: Positive  # rad/s


@kernel
def ekf_predict(quat, bias, cov, gyro_mean, dt, process):
    """Propagate one vehicle's filter one step with its mean gyro reading (rad/s).

    process (6,) is the diagonal of the process noise per step.
    """
    wx, wy, wz = (gyro_mean[0] - bias[0]) * dt, (gyro_mean[1] - bias[1]) * dt, (gyro_mean[2] - bias[2]) * dt
    q = qmul(quat[0], quat[1], quat[2], quat[3], *qexp(wx, wy, wz))
    norm = np.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    for k in range(4):
        quat[k] = q[k] / norm
    # F = [[I - [w dt]x, -I dt], [0, I]]; F P F^T written out over the 6 x 6 entries, because a
    # BLAS call per step (numba's @) cost more than this arithmetic at the 100 Hz rate of every vehicle
    f = np.eye(6)
    f[0, 1], f[0, 2], f[1, 0], f[1, 2], f[2, 0], f[2, 1] = wz, -wy, -wz, wx, wy, -wx
    for k in range(3):
        f[k, 3 + k] = -dt
    fp = np.empty((6, 6))
    _times_transposed(f, cov.T, fp)  # F P
    _times_transposed(fp, f, cov)  # (F P) F^T
    for k in range(6):
        cov[k, k] += process[k]


@kernel
def _times_transposed(a, b, out):
    """out = a @ b.T, for the small square matrices of the filter."""
    for r in range(a.shape[0]):
        for c in range(b.shape[0]):
            total = 0.0
            for m in range(a.shape[1]):
                total += a[r, m] * b[c, m]
            out[r, c] = total


@kernel
def ekf_update(quat, bias, cov, measured, measurement_var):
    """Correct one vehicle's filter with a measured attitude quaternion (w, x, y, z)."""
    d = qmul(quat[0], -quat[1], -quat[2], -quat[3], measured[0], measured[1], measured[2], measured[3])
    sign = 1.0 if d[0] >= 0 else -1.0
    residual = np.array([2.0 * sign * d[1], 2.0 * sign * d[2], 2.0 * sign * d[3]])
    inverse = _inverse_3x3(
        cov[0, 0] + measurement_var,
        cov[0, 1],
        cov[0, 2],
        cov[1, 0],
        cov[1, 1] + measurement_var,
        cov[1, 2],
        cov[2, 0],
        cov[2, 1],
        cov[2, 2] + measurement_var,
    )
    gain = np.empty((6, 3))  # K = P[:, :3] S^-1
    for r in range(6):
        for c in range(3):
            gain[r, c] = cov[r, 0] * inverse[0, c] + cov[r, 1] * inverse[1, c] + cov[r, 2] * inverse[2, c]
    correction = np.empty(6)
    for r in range(6):
        correction[r] = gain[r, 0] * residual[0] + gain[r, 1] * residual[1] + gain[r, 2] * residual[2]
    q = qmul(quat[0], quat[1], quat[2], quat[3], *qexp(correction[0], correction[1], correction[2]))
    norm = np.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    for k in range(4):
        quat[k] = q[k] / norm
    for k in range(3):
        bias[k] += correction[3 + k]
    new = np.empty((6, 6))  # P - K P[:3, :], then symmetrised
    for r in range(6):
        for c in range(6):
            new[r, c] = cov[r, c] - (gain[r, 0] * cov[0, c] + gain[r, 1] * cov[1, c] + gain[r, 2] * cov[2, c])
    for r in range(6):
        for c in range(6):
            cov[r, c] = 0.5 * (new[r, c] + new[c, r])


@kernel
def _inverse_3x3(a, b, c, d, e, f, g, h, i):
    """The inverse of [[a, b, c], [d, e, f], [g, h, i]] by cofactors (the innovation covariance,
    positive definite, so the determinant is positive)."""
    out = np.empty((3, 3))
    co_a, co_b, co_c = e * i - f * h, f * g - d * i, d * h - e * g
    scale = 1.0 / (a * co_a + b * co_b + c * co_c)
    out[0, 0], out[0, 1], out[0, 2] = co_a * scale, (c * h - b * i) * scale, (b * f - c * e) * scale
    out[1, 0], out[1, 1], out[1, 2] = co_b * scale, (a * i - c * g) * scale, (c * d - a * f) * scale
    out[2, 0], out[2, 1], out[2, 2] = co_c * scale, (b * g - a * h) * scale, (a * e - b * d) * scale
    return out


@kernel
def observer_predict(position, velocity, specific_force, quat, dt):
    """Integrate one vehicle's accelerometer specific force (body frame, m/s^2) over one step."""
    w, x, y, z = quat[0], quat[1], quat[2], quat[3]
    fx, fy, fz = specific_force[0], specific_force[1], specific_force[2]
    ax = (1 - 2 * (y * y + z * z)) * fx + 2 * (x * y - w * z) * fy + 2 * (x * z + w * y) * fz
    ay = 2 * (x * y + w * z) * fx + (1 - 2 * (x * x + z * z)) * fy + 2 * (y * z - w * x) * fz
    az = 2 * (x * z - w * y) * fx + 2 * (y * z + w * x) * fy + (1 - 2 * (x * x + y * y)) * fz + GRAVITY_Z
    for k, a in enumerate((ax, ay, az)):
        position[k] += velocity[k] * dt + 0.5 * a * dt * dt
        velocity[k] += a * dt


@kernel
def observer_update(position, velocity, measured, position_gain, velocity_gain):
    for k in range(3):
        error = measured[k] - position[k]
        position[k] += position_gain * error
        velocity[k] += velocity_gain * error


class AttitudeEKF:
    """Parameters, and the quaternion attitude (n, 4), gyro bias (n, 3) and covariance (n, 6, 6) of
    n envs, that :func:`ekf_predict` and :func:`ekf_update` advance in place."""

    def __init__(self, cfg: Mapping[str, Any], n: int):
        c = validate_config(EstimatorConfig, cfg, "estimator")
        self.dt = 1.0 / c.rate_hz
        gyro, walk, meas = c.gyro_noise, c.bias_random_walk, c.attitude_measurement_noise
        self.initial_var = np.r_[[c.initial_attitude_std**2] * 3, [c.initial_bias_std**2] * 3]
        # gyro white noise integrated over one prediction step; bias random walk
        self.process = np.r_[[gyro**2 * self.dt] * 3, [walk**2 * self.dt] * 3]
        self.measurement_var = meas**2
        self.quat = np.tile([1.0, 0, 0, 0], (n, 1))
        self.bias = np.zeros((n, 3))
        self.cov = np.tile(np.diag(self.initial_var), (n, 1, 1))

    def reset(self, index: int, quat: np.ndarray, bias: np.ndarray | None = None) -> None:
        """Start env ``index`` at ``quat`` with the gyro ``bias`` (rad/s; default none) and the initial
        covariance."""
        self.quat[index] = quat
        self.bias[index] = 0.0 if bias is None else bias
        self.cov[index] = np.diag(self.initial_var)


class TranslationObserver:
    """World-frame position (n, 3) in m and velocity (n, 3) in m/s for n envs."""

    def __init__(self, cfg: Mapping[str, Any], mocap_period: float, n: int):
        c = validate_config(EstimatorConfig, cfg, "estimator")
        self.dt = 1.0 / c.rate_hz
        bandwidth = c.translation_bandwidth
        self.position_gain = min(1.0, 2.0 * bandwidth * mocap_period)
        self.velocity_gain = bandwidth**2 * mocap_period  # 1/s
        self.position = np.zeros((n, 3))
        self.velocity = np.zeros((n, 3))

    def reset(self, index: int, position: np.ndarray, velocity: np.ndarray | None = None) -> None:
        """Start env ``index`` at the estimated ``position`` (m) and ``velocity`` (m/s; default 0)."""
        self.position[index] = position
        self.velocity[index] = 0.0 if velocity is None else velocity

    def steady_error(self, acceleration_bias: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The position and velocity errors (m, m/s) that a constant accelerometer bias (world frame,
        m/s^2) leaves in the estimates of a vehicle at rest: the fixed point of one filter step, a
        prediction and then an update. That is the step the kernels take when every filter step finds
        a new mocap sample (a mocap rate at least the filter's, as on the shipped vehicles); with a
        slower mocap it is an approximation."""
        dt, kp, kv = self.dt, self.position_gain, self.velocity_gain
        drift = np.asarray(acceleration_bias, dtype=float) * dt  # m/s of velocity error per step
        predicted = drift / kv  # position error after the prediction, which the update's kv cancels
        velocity_error = (kp * predicted - 0.5 * drift * dt) / dt
        return (1.0 - kp) * predicted, velocity_error
