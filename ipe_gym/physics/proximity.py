"""IPE models: the thrust ratio T/T_inf of a rotor near a surface below (ground) or above (ceiling),
and the in-wall force and torque (:mod:`ipe_gym.physics.wall`).

An IPE model is a component (:mod:`ipe_gym.components`) of kind ``"ipe_model"``: one class with a
``name`` (what ``proximity.<surface>.model`` selects), a ``Config`` (its parameters, validated,
unknown keys refused) and a ``kernel``, a plain function of the normalised distance x = d/R and the
parameter pointer ``p`` (the ``Config`` fields in declared order). Its ``family`` says what the
kernel computes and so where it may be selected:

- ``"thrust_ratio"`` (``proximity.ground``, ``proximity.ceiling``): ``kernel(x, p) -> T/T_inf``;
- ``"wall"`` (``proximity.wall``): ``kernel(x, p, out)`` writes the force and torque coefficients
  to ``out[0]``, ``out[1]`` (see :mod:`ipe_gym.physics.wall`).

Defining the class compiles the kernel to a C function (a numba ``cfunc``, cached on disk); the
simulator's compiled loop calls it through its address, so a user's model runs at the speed of a
built-in and nothing else is recompiled. The caller evaluates the kernel at
``max(x, min_distance_ratio)`` so the ratio stays bounded (eq. (1) diverges at d/R = 1/4), and at
x = inf where there is no surface. Adding a model::

    class Linear(IPEModel):
        name, family = "linear", "thrust_ratio"
        class Config(ComponentConfig):
            slope: Positive = 0.1
        @staticmethod
        def kernel(x: float, p: Float64Pointer) -> float:
            return 1.0 + max(0.0, p[0] * (2.0 - x))
    register(Linear)   # then proximity.ground.model: linear, proximity.ground.linear: {slope: 0.2}
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ipe_gym.components import REGISTRY, Component, ComponentConfig, NonNegative, Positive, register, validate_config
from ipe_gym.config import positive
from ipe_gym.kernels import PAIR_SIGNATURE, RATIO_SIGNATURE, Float64Pointer, call_pair, call_ratio, callback, kernel


@dataclass(frozen=True)
class Family:
    """What a family's kernels compute: their C signature and the config sections that select them."""

    signature: Any
    sections: tuple[str, ...]


FAMILIES = {
    "thrust_ratio": Family(RATIO_SIGNATURE, ("ground", "ceiling")),
    "wall": Family(PAIR_SIGNATURE, ("wall",)),
}


@kernel
def apply_ratio(address: int, floor: float, params: np.ndarray, values: np.ndarray, out: np.ndarray) -> None:
    """out = the thrust-ratio kernel at ``address`` over ``values`` (d/R), floored at ``floor``."""
    for i in range(values.size):
        out.flat[i] = call_ratio(address, max(values.flat[i], floor), params)


@kernel
def apply_pair(
    address: int, floor: float, params: np.ndarray, values: np.ndarray, first: np.ndarray, second: np.ndarray
) -> None:
    pair = np.empty(2)
    for i in range(values.size):
        call_pair(address, max(values.flat[i], floor), params, pair)
        first.flat[i], second.flat[i] = pair[0], pair[1]


class IPEModel(Component):
    """Base of every IPE model (module docstring). An instance is the model with its parameters."""

    kind: ClassVar[str] = "ipe_model"
    family: ClassVar[str]
    kernel: ClassVar[Callable[..., Any]]
    compiled: ClassVar[Any]  # the cfunc, set when the class is defined
    registry_key: ClassVar[str]  # family.name, set when the class is defined

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "kernel" in cls.__dict__:
            if getattr(cls, "family", None) not in FAMILIES:
                raise ValueError(f"IPE model {cls.__qualname__}: 'family' must be one of {', '.join(FAMILIES)}")
            fn = cls.__dict__["kernel"]
            fn = fn.__func__ if isinstance(fn, staticmethod) else fn
            cls.compiled = callback(FAMILIES[cls.family].signature)(fn)
        if "name" in cls.__dict__:
            cls.registry_key = f"{cls.family}.{cls.name}"  # the families share names ("none")

    @classmethod
    def validate_component(cls) -> None:
        """Checked by :func:`ipe_gym.components.register`."""
        if "compiled" not in cls.__dict__:
            raise ValueError(f"IPE model '{cls.name}' needs a static method 'kernel'")
        for field, info in cls.Config.model_fields.items():
            if info.annotation not in (float, int):  # pydantic keeps Annotated's constraints apart
                raise ValueError(
                    f"IPE model '{cls.name}': parameter '{field}' must be a number (its kernel reads floats)"
                )

    @classmethod
    def config_blocks(cls) -> Iterator[tuple[tuple[str, ...], dict[str, Any]]]:
        """The parameter block ``proximity.<surface>.<name>`` of every surface the family acts on."""
        for surface in FAMILIES[cls.family].sections:
            yield ("proximity", surface, cls.name), cls.Config().model_dump()

    def __init__(
        self,
        config: Mapping[str, Any] | ComponentConfig | None = None,
        *,
        key: str | None = None,
        min_distance_ratio: float = 0.5,
        **params: Any,
    ):
        key = key or f"proximity.<surface>.{self.name}"
        self.config = validate_config(self.Config, params if config is None else config, key)
        self.min_distance_ratio = positive(min_distance_ratio, "proximity.min_distance_ratio")

    @property
    def params(self) -> np.ndarray:
        """The kernel's ``p``: the Config fields in declared order, as float64."""
        return np.array([float(getattr(self.config, f)) for f in self.Config.model_fields], dtype=float)

    @property
    def address(self) -> int:
        """Address of the compiled kernel (what compiled loops call)."""
        return int(self.compiled.address)

    def __call__(self, distance_ratio: np.ndarray) -> Any:
        """The kernel over an array of d/R (the ratio; for a wall model, force and torque coefficients)."""
        values = np.asarray(distance_ratio, dtype=float)
        if self.family == "wall":
            first, second = np.empty_like(values), np.empty_like(values)
            apply_pair(self.address, self.min_distance_ratio, self.params, values, first, second)
            return first, second
        out = np.empty_like(values)
        apply_ratio(self.address, self.min_distance_ratio, self.params, values, out)
        return out

    def __repr__(self) -> str:
        fields = ", ".join(f"{k}={v!r}" for k, v in self.config.model_dump().items())
        return f"{type(self).__name__}({fields}{', ' if fields else ''}min_distance_ratio={self.min_distance_ratio})"


def _family_of(surface: str) -> str:
    for family, spec in FAMILIES.items():
        if surface in spec.sections:
            return family
    raise ValueError(f"no IPE model family acts on the surface {surface!r}")


def model_classes(surface: str) -> dict[str, type[IPEModel]]:
    """The registered IPE models that ``proximity.<surface>.model`` may select, by name."""
    family = _family_of(surface)
    return {cls.name: cls for _, cls in REGISTRY.items("ipe_model") if cls.family == family}


def make_ipe_model(section: Mapping[str, Any], surface: str, min_distance_ratio: float) -> IPEModel:
    """The model the config section ``proximity.<surface>`` selects, with the parameters of its
    ``<model name>`` block (defaults where the block is absent). Errors name the dotted key."""
    key = f"proximity.{surface}"
    if not isinstance(section, Mapping):
        raise ValueError(f"config key '{key}' must be a mapping")
    choices = model_classes(surface)
    name = section.get("model")
    if name not in choices:
        raise ValueError(f"config key '{key}.model' must be one of {', '.join(sorted(choices))}, got {name!r}")
    return choices[name](section.get(name) or {}, key=f"{key}.{name}", min_distance_ratio=min_distance_ratio)


# ------------------------------------------------------------------ built-in thrust-ratio models
@register
class CheesemanBennett(IPEModel):
    """Eq. (1) (Cheeseman and Bennett, 1955): T/T_inf = 1 / (1 - (R / 4d)^2)."""

    name, family = "cheeseman_bennett", "thrust_ratio"

    class Config(ComponentConfig):
        pass

    @staticmethod
    def kernel(x: float, p: Float64Pointer) -> float:
        return 1.0 / (1.0 - (0.25 / x) ** 2)


@register
class Exponential(IPEModel):
    """Eq. (2) (empirical in-ground model of the paper's ref. [5]): T/T_inf = a exp(-b d/R) + 1."""

    name, family = "exponential", "thrust_ratio"

    class Config(ComponentConfig):
        a: NonNegative = 0.379  # ratio - 1 at the surface (dimensionless)
        b: Positive = 0.4  # decay per rotor radius of distance

    @staticmethod
    def kernel(x: float, p: Float64Pointer) -> float:
        return p[0] * math.exp(-p[1] * x) + 1.0


@register
class MomentumCeiling(IPEModel):
    """Eq. (3) (in-ceiling model of the paper's ref. [18]): T/T_inf = 1/2 + 1/2 sqrt(1 + f_t / (8 (d/R)^2))."""

    name, family = "momentum_ceiling", "thrust_ratio"

    class Config(ComponentConfig):
        f_t: NonNegative = 5.5  # dimensionless

    @staticmethod
    def kernel(x: float, p: Float64Pointer) -> float:
        return 0.5 + 0.5 * math.sqrt(1.0 + p[0] / (8.0 * x * x))


@register
class NoEffect(IPEModel):
    """No in-proximity effect: the ratio is 1 everywhere."""

    name, family = "none", "thrust_ratio"

    class Config(ComponentConfig):
        pass

    @staticmethod
    def kernel(x: float, p: Float64Pointer) -> float:
        return 1.0
