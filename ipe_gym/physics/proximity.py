"""Thrust ratio T/T_inf of a rotor near a surface below (ground) or above (ceiling).

Every model is a small frozen dataclass. Its ``kernel`` is a compiled scalar function with the
common signature ``kernel(d_over_r, params) -> ratio`` (``inf`` for no surface gives 1), and its
``kind`` is the kernel's index in :func:`thrust_ratio`, through which the simulator's compiled loop
calls it (an index rather than the function itself, so that compiled code can be cached to disk:
numba keys a function argument by its address). Calling a model on an array applies its kernel
elementwise. Distances below ``min_distance_ratio`` are evaluated at that value so the ratio stays
bounded (eq. (1) diverges at d/R = 1/4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Callable, Mapping

import numpy as np

from ipe_gym.config import choice, positive
from ipe_gym.kernels import kernel


@kernel
def cheeseman_bennett_ratio(x, p):
    """Eq. (1): 1 / (1 - (R / 4d)^2); p = [min_distance_ratio]."""
    x = max(x, p[0])
    return 1.0 / (1.0 - (0.25 / x) ** 2)


@kernel
def exponential_ratio(x, p):
    """Eq. (2): a exp(-b d/R) + 1; p = [a, b, min_distance_ratio]."""
    return p[0] * math.exp(-p[1] * max(x, p[2])) + 1.0


@kernel
def momentum_ceiling_ratio(x, p):
    """Eq. (3): 1/2 + 1/2 sqrt(1 + f_t / (8 (d/R)^2)); p = [f_t, min_distance_ratio]."""
    x = max(x, p[1])
    return 0.5 + 0.5 * math.sqrt(1.0 + p[0] / (8.0 * x * x))


@kernel
def no_effect_ratio(x, p):
    return 1.0


@kernel
def thrust_ratio(kind, x, p):
    """The ratio of model ``kind`` (index into ``KERNELS``) at d/R = x with parameters p."""
    if kind == 0:
        return cheeseman_bennett_ratio(x, p)
    if kind == 1:
        return exponential_ratio(x, p)
    if kind == 2:
        return momentum_ceiling_ratio(x, p)
    return no_effect_ratio(x, p)


KERNELS = (cheeseman_bennett_ratio, exponential_ratio, momentum_ceiling_ratio, no_effect_ratio)


@kernel
def _apply(kind, params, values, out):
    for i in range(values.size):
        out.flat[i] = thrust_ratio(kind, values.flat[i], params)


class KernelModel:
    """A model dataclass with a compiled ``kernel(x, params)``: ``params`` is its fields in order,
    ``kind`` the kernel's index in its family's table (what compiled code dispatches on)."""

    family: tuple = ()
    kernel: Callable

    @property
    def kind(self) -> int:
        return type(self).family.index(self.kernel)

    @property
    def params(self) -> np.ndarray:
        return np.array([getattr(self, f.name) for f in fields(self)], dtype=float)


class _RatioModel(KernelModel):
    family = KERNELS

    def __call__(self, distance_ratio: np.ndarray) -> np.ndarray:
        values = np.asarray(distance_ratio, dtype=float)
        out = np.empty_like(values)
        _apply(self.kind, self.params, values, out)
        return out


@dataclass(frozen=True)
class CheesemanBennett(_RatioModel):
    """Eq. (1) (Cheeseman and Bennett, 1955)."""

    min_distance_ratio: float = 0.5
    kernel = staticmethod(cheeseman_bennett_ratio)


@dataclass(frozen=True)
class Exponential(_RatioModel):
    """Eq. (2) (empirical in-ground model of the paper's ref. [5])."""

    a: float = 0.379
    b: float = 0.4
    min_distance_ratio: float = 0.5
    kernel = staticmethod(exponential_ratio)


@dataclass(frozen=True)
class MomentumCeiling(_RatioModel):
    """Eq. (3) (in-ceiling model of the paper's ref. [18])."""

    f_t: float = 5.5
    min_distance_ratio: float = 0.5
    kernel = staticmethod(momentum_ceiling_ratio)


@dataclass(frozen=True)
class NoEffect(_RatioModel):
    """No in-proximity effect: the ratio is 1 everywhere."""

    min_distance_ratio: float = 0.5
    kernel = staticmethod(no_effect_ratio)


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
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"config key '{key}.{name}.{param}' must be a finite number, got {value!r}")
    return cls(**params, **shared)


def make_thrust_ratio_model(section: Mapping[str, Any], key: str, min_distance_ratio: float) -> Any:
    """The thrust-ratio model a config section (e.g. ``proximity.ground``) selects."""
    positive(min_distance_ratio, "proximity.min_distance_ratio")
    return model_from_section(section, key, THRUST_RATIO_MODELS, min_distance_ratio=float(min_distance_ratio))
