"""Quaternion helpers on batches (..., 4) in MuJoCo's (w, x, y, z) order; Euler angles are ZYX
(roll phi about x, pitch theta about y, yaw psi about z), radians."""

from __future__ import annotations

import numpy as np


def _empty(shape_of: np.ndarray, last: int) -> np.ndarray:
    return np.empty(shape_of.shape[:-1] + (last,))


# Written with index slices and preallocated outputs: np.stack and np.moveaxis cost several
# microseconds a call, which dominates on the (n, 4) batches of the physics loop.
def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = aw * bw - ax * bx - ay * by - az * bz
    out[..., 1] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 2] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 3] = aw * bz + ax * by - ay * bx + az * bw
    return out


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_from_rotvec(v: np.ndarray) -> np.ndarray:
    """Unit quaternion of the rotation vector v (..., 3)."""
    angle = np.sqrt((v * v).sum(axis=-1))
    half = 0.5 * angle
    # sin(half)/angle -> 1/2 as angle -> 0
    safe = np.where(angle > 1e-12, angle, 1.0)
    scale = np.where(angle > 1e-12, np.sin(half) / safe, 0.5)
    out = _empty(v, 4)
    out[..., 0] = np.cos(half)
    out[..., 1:] = v * scale[..., None]
    return out


def euler_from_quat(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = _empty(q, 3)
    out[..., 0] = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    out[..., 1] = np.arcsin(np.minimum(np.maximum(2 * (w * y - z * x), -1.0), 1.0))
    out[..., 2] = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return out


def quat_from_euler(e: np.ndarray) -> np.ndarray:
    e = np.asarray(e, dtype=float) * 0.5
    r, p, y = e[..., 0], e[..., 1], e[..., 2]
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    out = _empty(e, 4)
    out[..., 0] = cr * cp * cy + sr * sp * sy
    out[..., 1] = sr * cp * cy - cr * sp * sy
    out[..., 2] = cr * sp * cy + sr * cp * sy
    out[..., 3] = cr * cp * sy - sr * sp * cy
    return out


def rotation_from_quat(q: np.ndarray) -> np.ndarray:
    """Body-to-world rotation matrices (..., 3, 3)."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - w * z)
    out[..., 0, 2] = 2 * (x * z + w * y)
    out[..., 1, 0] = 2 * (x * y + w * z)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - w * x)
    out[..., 2, 0] = 2 * (x * z - w * y)
    out[..., 2, 1] = 2 * (y * z + w * x)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (a + np.pi) % (2 * np.pi) - np.pi


# ---- compiled scalar versions for the simulator's loop (one quaternion at a time) ----
import math  # noqa: E402

import numba  # noqa: E402


@numba.njit(cache=True)
def qmul(aw, ax, ay, az, bw, bx, by, bz):
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


@numba.njit(cache=True)
def qexp(vx, vy, vz):
    """Unit quaternion of the rotation vector (vx, vy, vz)."""
    angle = math.sqrt(vx * vx + vy * vy + vz * vz)
    if angle > 1e-12:
        s = math.sin(0.5 * angle) / angle
    else:
        s = 0.5
    return math.cos(0.5 * angle), vx * s, vy * s, vz * s


@numba.njit(cache=True)
def qeuler(w, x, y, z):
    """ZYX Euler angles (roll, pitch, yaw) of a unit quaternion."""
    sp = min(max(2 * (w * y - z * x), -1.0), 1.0)
    return (math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)), math.asin(sp),
            math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


@numba.njit(cache=True)
def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi
