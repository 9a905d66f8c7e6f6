"""Per-rotor in-proximity effects of every surface, from the ray readings.

Composition (stated assumption): a rotor's thrust ratio is the product of its in-ground and
in-ceiling ratios, each averaged over the rays across its disk, so a rotor half over an edge feels
about half the effect; each rotor feels the in-wall force and torque of its nearest wall.

The work is a compiled function of one vehicle, :func:`rotor_effects`, which takes the kernel
addresses of the three models the config selects (:mod:`ipe_gym.physics.proximity`); the
simulator's compiled loop calls it at the ray rate, and :meth:`ProximityEffects.evaluate` calls it
for a batch from Python.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Annotated, Any

import numpy as np
from pydantic import Field

from ipe_gym.components import ComponentConfig, Positive, validate_config
from ipe_gym.kernels import call_pair, call_ratio, kernel
from ipe_gym.physics.proximity import make_ipe_model
from ipe_gym.physics.rays import HORIZONTAL_DIRECTIONS, HORIZONTAL_VALUES, RayLayout

# a hit counts as a wall when its surface normal is within ~45 degrees of horizontal
WALL_NORMAL_MAX_Z = 0.7
# and when the ray meets it within 60 degrees of its normal: the four side rays always put one
# within 45 degrees of any vertical wall's normal, while grazing hits (a ray skimming a thin wall's
# side) would make ray length * cosine a spurious, tiny distance
MIN_WALL_COSINE = 0.5


class ProximityConfig(ComponentConfig):
    """``proximity``: the rays and the IPE models (see the vehicle base YAML for units and sources).
    The model blocks ``ground``, ``ceiling`` and ``wall`` are checked by the models they select."""

    ray_rate_hz: Positive  # ray casts per second
    d_max: Positive  # m, cap of the reported distances
    disk_rays: Annotated[int, Field(ge=0, strict=True)]  # rays on a ring across each rotor disk, plus the hub's
    ring_fraction: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False)]  # ring radius / R
    min_distance_ratio: Positive  # d/R below which every model is evaluated at this value
    ground: dict[str, Any]
    ceiling: dict[str, Any]
    wall: dict[str, Any]


def proximity_config(section: Mapping[str, Any]) -> ProximityConfig:
    return validate_config(ProximityConfig, section, "proximity")


@kernel
def rotor_effects(
    ground,
    ceiling,
    wall,
    readings,
    rotation,
    thrust,
    geometry,
    ground_p,
    ceiling_p,
    wall_p,
    ratio_out,
    wrench_out,
    intensity_out,
    distance_out,
):
    """Effects on one vehicle's rotors (as many as ``thrust`` has).

    ground, ceiling, wall: the models' kernel addresses; readings (n_values,) as laid out by
    :class:`~ipe_gym.physics.rays.RayLayout`; rotation (9,) body to world, row-major; thrust (rotors,) N; geometry
    (4 + rotors*3 + 4*3,) = [radius, samples per disk, d_max, min_distance_ratio, hubs, side
    directions]; outputs:
    ratio (rotors,), wrench (rotors, 6) world force and torque about the centre of mass, intensity (rotors, 3)
    = how strongly each rotor feels the ground (``|T/T_inf - 1|``), the ceiling (same) and the wall (its torque
    coefficient),
    distance (3,) = d_ground, d_ceiling, d_wall.
    """
    radius, samples, d_max, floor = geometry[0], int(geometry[1]), geometry[2], geometry[3]
    coefficients = np.empty(2)
    n_rotors = thrust.shape[0]
    sides = 4 + 3 * n_rotors  # where the side-ray directions start in geometry
    vertical = n_rotors * samples
    d_ground, d_ceiling, d_wall = math.inf, math.inf, math.inf
    for r in range(n_rotors):
        ground_sum, ceiling_sum = 0.0, 0.0
        for s in range(samples):
            down = readings[r * samples + s]
            up = readings[vertical + r * samples + s]
            ground_sum += call_ratio(ground, max(down / radius if down >= 0 else math.inf, floor), ground_p)
            ceiling_sum += call_ratio(ceiling, max(up / radius if up >= 0 else math.inf, floor), ceiling_p)
        ground_ratio, ceiling_ratio = ground_sum / samples, ceiling_sum / samples
        ratio = ground_ratio * ceiling_ratio
        hub_down, hub_up = readings[r * samples], readings[vertical + r * samples]
        if 0 <= hub_down < d_ground:
            d_ground = hub_down
        if 0 <= hub_up < d_ceiling:
            d_ceiling = hub_up

        # nearest wall: perpendicular distance = ray length * cos(ray, surface normal)
        best, nx, ny = math.inf, 0.0, 0.0
        for j in range(4):
            base = 2 * vertical + (r * 4 + j) * 4
            dist = readings[base]
            n0, n1, n2 = readings[base + 1], readings[base + 2], readings[base + 3]
            d0, d1, d2 = geometry[sides + 3 * j], geometry[sides + 1 + 3 * j], geometry[sides + 2 + 3 * j]
            look0 = rotation[0] * d0 + rotation[1] * d1 + rotation[2] * d2
            look1 = rotation[3] * d0 + rotation[4] * d1 + rotation[5] * d2
            look2 = rotation[6] * d0 + rotation[7] * d1 + rotation[8] * d2
            cosine = -(n0 * look0 + n1 * look1 + n2 * look2)
            if dist >= 0 and abs(n2) < WALL_NORMAL_MAX_Z and cosine >= MIN_WALL_COSINE and dist * cosine < best:
                best, nx, ny = dist * cosine, n0, n1
        call_pair(wall, max(best / radius, floor), wall_p, coefficients)
        force_coef, torque_coef = coefficients[0], coefficients[1]
        norm = math.sqrt(nx * nx + ny * ny)
        tx, ty = (-nx / norm, -ny / norm) if norm > 1e-9 else (0.0, 0.0)
        f = force_coef * thrust[r]
        fx, fy = f * tx, f * ty
        tau = torque_coef * thrust[r] * radius
        h0, h1, h2 = geometry[4 + 3 * r], geometry[5 + 3 * r], geometry[6 + 3 * r]
        lx = rotation[0] * h0 + rotation[1] * h1 + rotation[2] * h2
        ly = rotation[3] * h0 + rotation[4] * h1 + rotation[5] * h2
        lz = rotation[6] * h0 + rotation[7] * h1 + rotation[8] * h2
        # torque about z x toward (tilts the thrust toward the wall) plus lever x force
        wrench_out[r, 0], wrench_out[r, 1], wrench_out[r, 2] = fx, fy, 0.0
        wrench_out[r, 3] = -tau * ty - lz * fy
        wrench_out[r, 4] = tau * tx + lz * fx
        wrench_out[r, 5] = lx * fy - ly * fx
        ratio_out[r] = ratio
        intensity_out[r, 0] = abs(ground_ratio - 1.0)
        intensity_out[r, 1] = abs(ceiling_ratio - 1.0)
        intensity_out[r, 2] = torque_coef
        d_wall = min(d_wall, best)
    distance_out[0] = min(d_ground, d_max)
    distance_out[1] = min(d_ceiling, d_max)
    distance_out[2] = min(d_wall, d_max)


@dataclass
class RotorEffects:
    """What the surfaces do to each rotor, for n envs.

    thrust_ratio: (n, rotors) T/T_inf applied to each rotor.
    wall_wrench: (n, rotors, 6) per rotor, world-frame force (N) and torque about the centre of mass (N m).
    intensity: (n, rotors, 3) how strongly each rotor feels the ground, ceiling and wall (drives
    the nuisance effects, see ipe_gym.physics.nuisance).
    distance: (n, 3) m, d_ground, d_ceiling, d_wall: nearest rotor hub to the surface below, above
    and beside, capped at d_max.
    """

    thrust_ratio: np.ndarray
    wall_wrench: np.ndarray
    intensity: np.ndarray
    distance: np.ndarray

    @classmethod
    def empty(cls, n: int, rotors: int) -> RotorEffects:
        return cls(np.ones((n, rotors)), np.zeros((n, rotors, 6)), np.zeros((n, rotors, 3)), np.zeros((n, 3)))

    @property
    def d_ground(self) -> np.ndarray:
        return self.distance[:, 0]

    @property
    def d_ceiling(self) -> np.ndarray:
        return self.distance[:, 1]

    @property
    def d_wall(self) -> np.ndarray:
        return self.distance[:, 2]


class ProximityEffects:
    """The models the ``proximity`` config selects, and the geometry their kernel needs."""

    def __init__(self, proximity: Mapping[str, Any], layout: RayLayout):
        if HORIZONTAL_VALUES != 4:
            raise ValueError("the effects kernel reads a distance and a normal (4 values) per side ray")
        self.layout = layout
        self.radius = layout.rotor_radius
        c = proximity_config(proximity)
        self.d_max, floor = c.d_max, c.min_distance_ratio
        self.ground = make_ipe_model(c.ground, "ground", floor)
        self.ceiling = make_ipe_model(c.ceiling, "ceiling", floor)
        self.wall = make_ipe_model(c.wall, "wall", floor)
        self.kernels = (self.ground.address, self.ceiling.address, self.wall.address)
        self.geometry = np.concatenate(
            [
                [self.radius, layout.samples_per_disk, self.d_max, floor],
                layout.rotor_positions.ravel(),
                HORIZONTAL_DIRECTIONS.ravel(),
            ]
        )
        self.ground_params, self.ceiling_params, self.wall_params = (
            self.ground.params,
            self.ceiling.params,
            self.wall.params,
        )

    def evaluate(self, readings: np.ndarray, rotation: np.ndarray, rotor_thrust: np.ndarray) -> RotorEffects:
        """Effects for readings (n, layout.n_values), body-to-world rotations (n, 3, 3) and the
        rotors' current thrusts (n, rotors) in N."""
        n = readings.shape[0]
        out = RotorEffects.empty(n, self.layout.n_rotors)
        for i in range(n):
            rotor_effects(
                *self.kernels,
                np.ascontiguousarray(readings[i], dtype=float),
                np.ascontiguousarray(rotation[i], dtype=float).ravel(),
                np.ascontiguousarray(rotor_thrust[i], dtype=float),
                self.geometry,
                self.ground_params,
                self.ceiling_params,
                self.wall_params,
                out.thrust_ratio[i],
                out.wall_wrench[i],
                out.intensity[i],
                out.distance[i],
            )
        return out


def nearest_wall_direction(readings: np.ndarray, rotation: np.ndarray, layout: RayLayout) -> np.ndarray:
    """Unit vector (3,), world frame, from the vehicle toward its nearest wall under the same hit
    rules as the effects kernel (zero when no side ray sees a wall). For oracle observations only;
    the estimators must infer the side from the motor pairs."""
    _, _, side_distance, side_normal = layout.split(np.asarray(readings, dtype=float)[None])
    look = HORIZONTAL_DIRECTIONS @ np.asarray(rotation, dtype=float).reshape(3, 3).T  # (4, 3) world
    normal = side_normal[0]  # (rotors, 4, 3)
    cosine = -(normal * look[None]).sum(axis=-1)
    valid = (side_distance[0] >= 0) & (np.abs(normal[..., 2]) < WALL_NORMAL_MAX_Z) & (cosine >= MIN_WALL_COSINE)
    if not valid.any():
        return np.zeros(3)
    perpendicular = np.where(valid, side_distance[0] * cosine, np.inf)
    r, j = np.unravel_index(np.argmin(perpendicular), perpendicular.shape)
    toward = -normal[r, j].copy()
    toward[2] = 0.0
    norm = np.linalg.norm(toward)
    return toward / norm if norm > 1e-9 else np.zeros(3)
