"""Where the distance-measuring rays sit on each rotor, and how their readings are laid out.

Per rotor, ``1 + disk_rays`` rays sample the disk (the hub, then a ring at ``ring_fraction * R``)
looking down along the rotor axis, the same set looking up, and four rays from the hub look along
the body's +x, -x, +y, -y in the rotor plane. The scene builder turns each ray into a MuJoCo site
with a rangefinder sensor, so MuJoCo casts them inside ``mj_step``; vertical rays report their
distance, horizontal ones their distance and the hit surface's normal (world frame).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# rangefinders look along their site's +z axis; these quaternions (w, x, y, z) turn +z into each direction
LOOK_DOWN = (0.0, 1.0, 0.0, 0.0)
LOOK_UP = (1.0, 0.0, 0.0, 0.0)
_H = float(np.sqrt(0.5))
HORIZONTAL_DIRECTIONS = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0]])
HORIZONTAL_QUATS = ((_H, 0.0, _H, 0.0), (_H, 0.0, -_H, 0.0), (_H, -_H, 0.0, 0.0), (_H, _H, 0.0, 0.0))
HORIZONTAL_VALUES = 4  # distance + normal (3)


@dataclass(frozen=True)
class RaySite:
    name: str
    position: tuple[float, float, float]  # body frame, m
    quat: tuple[float, float, float, float]
    with_normal: bool


@dataclass(frozen=True)
class RayLayout:
    """Ray geometry of a vehicle: rotor hub positions (body frame, m), rotor radius R (m)."""

    rotor_positions: np.ndarray  # (n_rotors, 3)
    rotor_radius: float
    disk_rays: int = 4
    ring_fraction: float = 0.7

    @property
    def n_rotors(self) -> int:
        return int(self.rotor_positions.shape[0])

    @property
    def samples_per_disk(self) -> int:
        return 1 + self.disk_rays

    @property
    def n_values(self) -> int:
        """Sensor values all rays produce together."""
        n_vertical = 2 * self.n_rotors * self.samples_per_disk
        return n_vertical + self.n_rotors * len(HORIZONTAL_DIRECTIONS) * HORIZONTAL_VALUES

    def disk_offsets(self) -> np.ndarray:
        """(samples_per_disk, 3) offsets of a disk's rays from the hub: the hub first, then the ring."""
        angles = 2.0 * np.pi * np.arange(self.disk_rays) / max(self.disk_rays, 1) + np.pi / 4
        ring = self.ring_fraction * self.rotor_radius * np.stack([np.cos(angles), np.sin(angles), 0 * angles], 1)
        return np.vstack([np.zeros((1, 3)), ring])

    def sites(self) -> list[RaySite]:
        """Every ray, in the order of their sensor values."""
        out: list[RaySite] = []
        offsets = self.disk_offsets()
        for look, quat in (("down", LOOK_DOWN), ("up", LOOK_UP)):
            for r, hub in enumerate(self.rotor_positions):
                for s, off in enumerate(offsets):
                    out.append(RaySite(f"ray_{look}{r + 1}_{s}", tuple(hub + off), quat, False))
        for r, hub in enumerate(self.rotor_positions):
            for j, quat in enumerate(HORIZONTAL_QUATS):
                out.append(RaySite(f"ray_side{r + 1}_{j}", tuple(hub), quat, True))
        return out

    def split(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Readings (n_envs, n_values) -> down (n, rotors, samples), up (same), side distance
        (n, rotors, 4) and side normal (n, rotors, 4, 3). Misses read -1."""
        n = values.shape[0]
        k = self.n_rotors * self.samples_per_disk
        down = values[:, :k].reshape(n, self.n_rotors, self.samples_per_disk)
        up = values[:, k : 2 * k].reshape(n, self.n_rotors, self.samples_per_disk)
        side = values[:, 2 * k :].reshape(n, self.n_rotors, len(HORIZONTAL_DIRECTIONS), HORIZONTAL_VALUES)
        return down, up, side[..., 0], side[..., 1:]
