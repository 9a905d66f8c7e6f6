"""Quaternion helpers on batches (..., 4) in MuJoCo's (w, x, y, z) order; Euler angles are ZYX
(roll phi about x, pitch theta about y, yaw psi about z), radians."""

from __future__ import annotations

import math

import numpy as np

from ipe_gym.kernels import kernel


def quat_from_euler(e: np.ndarray) -> np.ndarray:
    """Unit quaternion (..., 4) of ZYX Euler angles (..., 3)."""
    e = np.asarray(e, dtype=float) * 0.5
    r, p, y = e[..., 0], e[..., 1], e[..., 2]
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    out = np.empty(e.shape[:-1] + (4,))
    out[..., 0] = cr * cp * cy + sr * sp * sy
    out[..., 1] = sr * cp * cy - cr * sp * sy
    out[..., 2] = cr * sp * cy + sr * cp * sy
    out[..., 3] = cr * cp * sy - sr * sp * cy
    return out


def quat_rotate(quat: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """Vectors (..., 3) turned by unit quaternions (..., 4): a body-frame vector into the world frame
    by the body's attitude. One ``vector`` (3,) is turned by every quaternion."""
    w, u = quat[..., :1], quat[..., 1:]
    v = np.broadcast_to(vector, u.shape)
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (a + np.pi) % (2 * np.pi) - np.pi


# compiled scalar helpers for the simulator's loop, one quaternion (w, x, y, z) at a time


@kernel
def qmul(aw, ax, ay, az, bw, bx, by, bz):
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


@kernel
def qexp(vx, vy, vz):
    """Unit quaternion of the rotation vector (vx, vy, vz)."""
    angle = math.sqrt(vx * vx + vy * vy + vz * vz)
    if angle > 1e-12:
        s = math.sin(0.5 * angle) / angle
    else:
        s = 0.5
    return math.cos(0.5 * angle), vx * s, vy * s, vz * s


@kernel
def qeuler(w, x, y, z):
    """ZYX Euler angles (roll, pitch, yaw) of a unit quaternion."""
    sp = min(max(2 * (w * y - z * x), -1.0), 1.0)
    return (
        math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
        math.asin(sp),
        math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)),
    )


@kernel
def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def heading_to_world(forward: np.ndarray, left: np.ndarray, yaw: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """A horizontal vector given in the heading frame (forward, left) at ``yaw`` rad, in world x, y;
    ``-yaw`` turns a world vector into the heading frame."""
    c, s = np.cos(yaw), np.sin(yaw)
    return c * forward - s * left, s * forward + c * left
