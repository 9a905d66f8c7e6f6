"""In-wall effect of one rotor: a horizontal force toward the wall and a torque into it.

Form chosen (the paper's eq. (4) leaves gamma_h empirical): both scale with the rotor's thrust and
decay exponentially with the normalised wall distance x = d_w / R,

    F_h = force_ratio  * exp(-decay * x) * T                (N, toward the wall)
    tau = torque_ratio * exp(-decay * x) * T * R            (N m, tilting the thrust toward the wall)

so the vehicle is pulled into the wall and rolled toward it (paper, section II and Fig. 2(c)); the
attitude loop must then command the rotors nearest the wall harder than the far ones, which is the
motor-pair difference of Fig. 2(f). Called with x of any shape, returns the two coefficients
(force per newton of thrust, torque per newton of thrust and metre of rotor radius).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Protocol

import numpy as np

from ipe_gym.physics.proximity import model_from_section


class WallModel(Protocol):
    min_distance_ratio: float

    def __call__(self, distance_ratio: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class ExponentialWall:
    """Exponentially decaying in-wall force and torque (module docstring)."""

    force_ratio: float = 0.03
    torque_ratio: float = 0.287
    decay: float = 0.5
    min_distance_ratio: float = 0.5

    def __call__(self, distance_ratio: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        shape = np.exp(-self.decay * np.maximum(distance_ratio, self.min_distance_ratio))
        return self.force_ratio * shape, self.torque_ratio * shape


@dataclass(frozen=True)
class NoWallEffect:
    """No in-wall effect."""

    min_distance_ratio: float = 0.5

    def __call__(self, distance_ratio: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        zero = np.zeros_like(np.asarray(distance_ratio, dtype=float))
        return zero, zero.copy()


WALL_MODELS: dict[str, type] = {"exponential_wall": ExponentialWall, "none": NoWallEffect}


def make_wall_model(section: Mapping[str, Any], key: str, min_distance_ratio: float) -> WallModel:
    """The wall model a config section (``proximity.wall``) selects."""
    return model_from_section(section, key, WALL_MODELS, min_distance_ratio=float(min_distance_ratio))
