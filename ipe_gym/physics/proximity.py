"""Thrust ratio T/T_inf of a rotor near a surface below (ground) or above (ceiling).

Every model is a small frozen dataclass called with the normalised distance ``d/R`` (any shape;
``inf`` for no surface) and returning the ratio, which is 1 far away. Distances below
``min_distance_ratio`` are evaluated at that value so the ratio stays bounded (eq. (1) diverges at
d/R = 1/4).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Mapping, Protocol

import numpy as np

from ipe_gym.config import choice, positive


class ThrustRatioModel(Protocol):
    min_distance_ratio: float

    def __call__(self, distance_ratio: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class CheesemanBennett:
    """Eq. (1): T/T_inf = 1 / (1 - (R / 4d)^2) (Cheeseman and Bennett, 1955)."""

    min_distance_ratio: float = 0.5

    def __call__(self, distance_ratio: np.ndarray) -> np.ndarray:
        x = np.maximum(distance_ratio, self.min_distance_ratio)
        return 1.0 / (1.0 - (0.25 / x) ** 2)


@dataclass(frozen=True)
class Exponential:
    """Eq. (2): T/T_inf = a exp(-b d/R) + 1 (empirical in-ground model of the paper's ref. [5])."""

    a: float = 0.379
    b: float = 0.4
    min_distance_ratio: float = 0.5

    def __call__(self, distance_ratio: np.ndarray) -> np.ndarray:
        x = np.maximum(distance_ratio, self.min_distance_ratio)
        return self.a * np.exp(-self.b * x) + 1.0


@dataclass(frozen=True)
class MomentumCeiling:
    """Eq. (3): T/T_inf = 1/2 + 1/2 sqrt(1 + f_t / (8 (d/R)^2)) (in-ceiling model, paper's ref. [18])."""

    f_t: float = 5.5
    min_distance_ratio: float = 0.5

    def __call__(self, distance_ratio: np.ndarray) -> np.ndarray:
        x = np.maximum(distance_ratio, self.min_distance_ratio)
        return 0.5 + 0.5 * np.sqrt(1.0 + self.f_t / (8.0 * x * x))


@dataclass(frozen=True)
class NoEffect:
    """No in-proximity effect: the ratio is 1 everywhere."""

    min_distance_ratio: float = 0.5

    def __call__(self, distance_ratio: np.ndarray) -> np.ndarray:
        return np.ones_like(np.asarray(distance_ratio, dtype=float))


THRUST_RATIO_MODELS: dict[str, type] = {
    "cheeseman_bennett": CheesemanBennett,
    "exponential": Exponential,
    "momentum_ceiling": MomentumCeiling,
    "none": NoEffect,
}


def model_from_section(
    section: Mapping[str, Any], key: str, registry: Mapping[str, type], **shared: Any
) -> Any:
    """Build ``registry[section["model"]]`` from the parameter block ``section[<model name>]``.

    ``shared`` holds parameters common to every model (``min_distance_ratio``). Errors name the key.
    """
    name = choice(section.get("model"), f"{key}.model", registry)
    cls = registry[name]
    params = dict(section.get(name) or {})
    allowed = {f.name for f in fields(cls)} - set(shared)
    for param, value in params.items():
        if param not in allowed:
            raise ValueError(
                f"unknown config key '{key}.{name}.{param}' (parameters of {name}: {', '.join(sorted(allowed)) or 'none'})"
            )
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"config key '{key}.{name}.{param}' must be a number, got {value!r}")
    return cls(**params, **shared)


def make_thrust_ratio_model(section: Mapping[str, Any], key: str, min_distance_ratio: float) -> ThrustRatioModel:
    """The thrust-ratio model a config section (e.g. ``proximity.ground``) selects."""
    positive(min_distance_ratio, "proximity.min_distance_ratio")
    return model_from_section(section, key, THRUST_RATIO_MODELS, min_distance_ratio=float(min_distance_ratio))
