"""Per-rotor in-proximity effects of every surface, from the ray readings (batched over envs).

Composition (stated assumption): a rotor's thrust ratio is the product of its in-ground and
in-ceiling ratios, each averaged over the rays across its disk, so a rotor half over an edge feels
about half the effect; each rotor feels the in-wall force and torque of its nearest wall.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ipe_gym.config import positive
from ipe_gym.physics.proximity import make_thrust_ratio_model
from ipe_gym.physics.rays import HORIZONTAL_DIRECTIONS, RayLayout
from ipe_gym.physics.wall import make_wall_model

# a hit counts as a wall when its surface normal is within ~45 degrees of horizontal
_WALL_NORMAL_MAX_Z = 0.7


@dataclass
class RotorEffects:
    """What the surfaces do to each rotor, for n envs and 4 rotors.

    thrust_ratio: (n, 4) T/T_inf applied to each rotor.
    wall_wrench: (n, 4, 6) per rotor, world-frame force (N) and torque about the centre of mass (N m).
    intensity: (n, 4) how strongly each rotor feels a surface (drives the wake noise).
    d_ground, d_ceiling, d_wall: (n,) m, nearest rotor hub to the surface below, above and beside,
        capped at d_max.
    """

    thrust_ratio: np.ndarray
    wall_wrench: np.ndarray
    intensity: np.ndarray
    d_ground: np.ndarray
    d_ceiling: np.ndarray
    d_wall: np.ndarray


class ProximityEffects:
    """Turns ray readings into :class:`RotorEffects` with the models the ``proximity`` config selects."""

    def __init__(self, proximity: Mapping[str, Any], layout: RayLayout):
        self.layout = layout
        self.radius = layout.rotor_radius
        self.d_max = positive(proximity.get("d_max"), "proximity.d_max")
        floor = proximity.get("min_distance_ratio")
        self.ground = make_thrust_ratio_model(proximity["ground"], "proximity.ground", floor)
        self.ceiling = make_thrust_ratio_model(proximity["ceiling"], "proximity.ceiling", floor)
        self.wall = make_wall_model(proximity["wall"], "proximity.wall", floor)

    def evaluate(self, readings: np.ndarray, rotation: np.ndarray, rotor_thrust: np.ndarray) -> RotorEffects:
        """Effects for readings (n, layout.n_values), body-to-world rotations (n, 3, 3) and the
        rotors' current thrusts (n, 4) in N."""
        down, up, side_dist, side_normal = self.layout.split(readings)
        down = np.where(down < 0, np.inf, down)
        up = np.where(up < 0, np.inf, up)
        ground_ratio = self.ground(down / self.radius).mean(axis=-1)
        ceiling_ratio = self.ceiling(up / self.radius).mean(axis=-1)

        # perpendicular distance to a wall = ray length * cos(angle between ray and surface normal)
        look = rotation @ HORIZONTAL_DIRECTIONS.T  # (n, 3, 4 dirs): world direction of each side ray
        cosine = -(side_normal * np.swapaxes(look, 1, 2)[:, None]).sum(axis=-1)
        is_wall = (side_dist >= 0) & (np.abs(side_normal[..., 2]) < _WALL_NORMAL_MAX_Z) & (cosine > 1e-3)
        perpendicular = np.where(is_wall, side_dist * cosine, np.inf)
        nearest = np.argmin(perpendicular, axis=-1)  # (n, rotors)
        d_wall_rotor = np.take_along_axis(perpendicular, nearest[..., None], -1)[..., 0]
        normal = np.take_along_axis(side_normal, nearest[..., None, None], 2)[:, :, 0]  # (n, rotors, 3)
        toward = -normal * np.array([1.0, 1.0, 0.0])
        toward /= np.maximum(np.linalg.norm(toward, axis=-1, keepdims=True), 1e-9)
        force_coef, torque_coef = self.wall(d_wall_rotor / self.radius)

        force = (force_coef * rotor_thrust)[..., None] * toward
        # torque axis z x toward: tilts the thrust vector toward the wall
        axis = np.zeros_like(toward)
        axis[..., 0], axis[..., 1] = -toward[..., 1], toward[..., 0]
        lever = np.swapaxes(rotation @ self.layout.rotor_positions.T, 1, 2)  # (n, rotors, 3)
        wrench = np.empty(force.shape[:-1] + (6,))
        wrench[..., :3] = force
        wrench[..., 3:] = (torque_coef * rotor_thrust * self.radius)[..., None] * axis
        # lever x force, written out: np.cross costs tens of microseconds on small batches
        wrench[..., 3] += lever[..., 1] * force[..., 2] - lever[..., 2] * force[..., 1]
        wrench[..., 4] += lever[..., 2] * force[..., 0] - lever[..., 0] * force[..., 2]
        wrench[..., 5] += lever[..., 0] * force[..., 1] - lever[..., 1] * force[..., 0]

        thrust_ratio = ground_ratio * ceiling_ratio
        return RotorEffects(
            thrust_ratio=thrust_ratio,
            wall_wrench=wrench,
            intensity=np.abs(thrust_ratio - 1.0) + torque_coef,
            d_ground=np.minimum(down[..., 0].min(axis=-1), self.d_max),
            d_ceiling=np.minimum(up[..., 0].min(axis=-1), self.d_max),
            d_wall=np.minimum(d_wall_rotor.min(axis=-1), self.d_max),
        )
