"""In-wall effect of one rotor: a horizontal force toward the wall and a torque into it.

Form chosen (the paper's eq. (4) leaves gamma_h empirical): both scale with the rotor's thrust and
decay exponentially with the normalised wall distance x = d_w / R,

    F_h = force_ratio  * exp(-decay * x) * T                (N, toward the wall)
    tau = torque_ratio * exp(-decay * x) * T * R            (N m, tilting the thrust toward the wall)

so the vehicle is pulled into the wall and rolled toward it (paper, section II and Fig. 2(c)); the
attitude loop must then command the rotors nearest the wall harder than the far ones, which is the
motor-pair difference of Fig. 2(f). A model's compiled ``kernel(x, params)`` returns the two
coefficients (force per newton of thrust, torque per newton of thrust and metre of rotor radius);
calling the model on an array returns both as arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ipe_gym.kernels import kernel
from ipe_gym.physics.proximity import KernelModel, model_from_section


@kernel
def exponential_wall_coefficients(x, p):
    """p = [force_ratio, torque_ratio, decay, min_distance_ratio]."""
    shape = math.exp(-p[2] * max(x, p[3]))
    return p[0] * shape, p[1] * shape


@kernel
def no_wall_coefficients(x, p):
    return 0.0, 0.0


@kernel
def wall_coefficients(kind, x, p):
    """The coefficients of model ``kind`` (index into ``KERNELS``); see proximity.thrust_ratio."""
    if kind == 0:
        return exponential_wall_coefficients(x, p)
    return no_wall_coefficients(x, p)


KERNELS = (exponential_wall_coefficients, no_wall_coefficients)


@kernel
def _apply(kind, params, values, force, torque):
    for i in range(values.size):
        force.flat[i], torque.flat[i] = wall_coefficients(kind, values.flat[i], params)


class _WallModel(KernelModel):
    family = KERNELS

    def __call__(self, distance_ratio: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        values = np.asarray(distance_ratio, dtype=float)
        force, torque = np.empty_like(values), np.empty_like(values)
        _apply(self.kind, self.params, values, force, torque)
        return force, torque


@dataclass(frozen=True)
class ExponentialWall(_WallModel):
    """Exponentially decaying in-wall force and torque (module docstring)."""

    force_ratio: float = 0.03
    torque_ratio: float = 0.287
    decay: float = 0.5
    min_distance_ratio: float = 0.5
    kernel = staticmethod(exponential_wall_coefficients)


@dataclass(frozen=True)
class NoWallEffect(_WallModel):
    """No in-wall effect."""

    min_distance_ratio: float = 0.5
    kernel = staticmethod(no_wall_coefficients)


WALL_MODELS: dict[str, type] = {"exponential_wall": ExponentialWall, "none": NoWallEffect}


def make_wall_model(section: Mapping[str, Any], key: str, min_distance_ratio: float) -> Any:
    """The wall model a config section (``proximity.wall``) selects."""
    return model_from_section(section, key, WALL_MODELS, min_distance_ratio=float(min_distance_ratio))
