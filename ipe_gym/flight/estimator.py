"""State estimation, batched over envs: an attitude EKF and a translational observer.

AttitudeEKF: multiplicative EKF (error state: small rotation dtheta and gyro bias, 6 states) that
predicts with the gyro at ``estimator.rate_hz`` (the Crazyflie's filter predicts at 100 Hz) and
corrects with motion-capture attitude. The paper's attitude error Theta_e is this filter's Euler
angles minus the measured (motion-capture) ones.

TranslationObserver: position and velocity from the accelerometer (rotated by the EKF attitude)
corrected by motion-capture position with fixed gains: a critically damped observer of bandwidth
``estimator.translation_bandwidth``, the steady state of a constant-velocity Kalman filter.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from ipe_gym.config import positive
from ipe_gym.flight.rotations import quat_conjugate, quat_from_rotvec, quat_multiply, rotation_from_quat

_GRAVITY = np.array([0.0, 0.0, -9.81])


def _transition(omega_dt: np.ndarray, dt: float) -> np.ndarray:
    """Error-state transition F = [[I - [omega dt]x, -I dt], [0, I]] for each env, (n, 6, 6)."""
    f = np.zeros((omega_dt.shape[0], 6, 6))
    f[:, range(6), range(6)] = 1.0
    f[:, 0, 1], f[:, 0, 2] = omega_dt[:, 2], -omega_dt[:, 1]
    f[:, 1, 0], f[:, 1, 2] = -omega_dt[:, 2], omega_dt[:, 0]
    f[:, 2, 0], f[:, 2, 1] = omega_dt[:, 1], -omega_dt[:, 0]
    f[:, range(3), range(3, 6)] = -dt
    return f


class AttitudeEKF:
    """Quaternion attitude and gyro bias for n envs."""

    def __init__(self, cfg: Mapping[str, Any], n: int):
        self.dt = 1.0 / positive(cfg["rate_hz"], "estimator.rate_hz")
        gyro = positive(cfg["gyro_noise"], "estimator.gyro_noise")
        walk = positive(cfg["bias_random_walk"], "estimator.bias_random_walk", allow_zero=True)
        meas = positive(cfg["attitude_measurement_noise"], "estimator.attitude_measurement_noise")
        self.initial_var = np.r_[
            [positive(cfg["initial_attitude_std"], "estimator.initial_attitude_std") ** 2] * 3,
            [positive(cfg["initial_bias_std"], "estimator.initial_bias_std") ** 2] * 3,
        ]
        # gyro white noise integrated over one prediction step; bias random walk
        self.process = np.diag(np.r_[[gyro**2 * self.dt] * 3, [walk**2 * self.dt] * 3])
        self.measurement = np.eye(3) * meas**2
        self.quat = np.tile([1.0, 0, 0, 0], (n, 1))
        self.bias = np.zeros((n, 3))
        self.cov = np.tile(np.diag(self.initial_var), (n, 1, 1))

    def reset(self, index: np.ndarray | slice, quat: np.ndarray) -> None:
        self.quat[index] = quat
        self.bias[index] = 0.0
        self.cov[index] = np.diag(self.initial_var)

    def predict(self, gyro_mean: np.ndarray) -> None:
        """Propagate one step with the mean gyro reading (n, 3) of the step (rad/s)."""
        omega = gyro_mean - self.bias
        self.quat = quat_multiply(self.quat, quat_from_rotvec(omega * self.dt))
        self.quat /= np.linalg.norm(self.quat, axis=-1, keepdims=True)
        f = _transition(omega * self.dt, self.dt)
        self.cov = f @ self.cov @ np.swapaxes(f, -1, -2) + self.process

    def update(self, measured_quat: np.ndarray, mask: np.ndarray | None = None) -> None:
        """Correct with measured attitude quaternions (n, 4); ``mask`` (n,) picks the envs that have one."""
        delta = quat_multiply(quat_conjugate(self.quat), measured_quat)
        residual = 2.0 * delta[:, 1:] * np.sign(delta[:, :1] + 1e-12)
        s = self.cov[:, :3, :3] + self.measurement
        gain = self.cov[:, :, :3] @ np.linalg.inv(s)  # (n, 6, 3)
        if mask is not None:
            gain = gain * mask[:, None, None]
        correction = np.einsum("nij,nj->ni", gain, residual)
        self.quat = quat_multiply(self.quat, quat_from_rotvec(correction[:, :3]))
        self.quat /= np.linalg.norm(self.quat, axis=-1, keepdims=True)
        self.bias = self.bias + correction[:, 3:]
        self.cov = self.cov - gain @ self.cov[:, :3, :]
        self.cov = 0.5 * (self.cov + np.swapaxes(self.cov, -1, -2))


class TranslationObserver:
    """World-frame position (m) and velocity (m/s) for n envs."""

    def __init__(self, cfg: Mapping[str, Any], mocap_period: float, n: int):
        self.dt = 1.0 / positive(cfg["rate_hz"], "estimator.rate_hz")
        bandwidth = positive(cfg["translation_bandwidth"], "estimator.translation_bandwidth")
        self.position_gain = min(1.0, 2.0 * bandwidth * mocap_period)
        self.velocity_gain = bandwidth**2 * mocap_period  # 1/s
        self.position = np.zeros((n, 3))
        self.velocity = np.zeros((n, 3))

    def reset(self, index: np.ndarray | slice, position: np.ndarray) -> None:
        self.position[index] = position
        self.velocity[index] = 0.0

    def predict(self, specific_force: np.ndarray, quat: np.ndarray) -> None:
        """Integrate the accelerometer's specific force (body frame, m/s^2) over one step."""
        accel = np.einsum("nij,nj->ni", rotation_from_quat(quat), specific_force) + _GRAVITY
        self.position = self.position + self.velocity * self.dt + 0.5 * accel * self.dt**2
        self.velocity = self.velocity + accel * self.dt

    def update(self, measured_position: np.ndarray, mask: np.ndarray | None = None) -> None:
        error = measured_position - self.position
        if mask is not None:
            error = error * mask[:, None]
        self.position = self.position + self.position_gain * error
        self.velocity = self.velocity + self.velocity_gain * error
