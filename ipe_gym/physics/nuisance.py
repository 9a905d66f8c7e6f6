"""Nuisance effects as components: what makes a real vehicle's signals messier than its physics.

A nuisance effect is a class of kind ``"nuisance"``: a ``name``, a ``Config`` (its block in the
config, at ``section``; ``("nuisance", name)`` unless it says otherwise), and a ``kernel`` that
runs every physics substep for each vehicle, compiled (like an IPE model's) to a C function the
simulator's loop calls through its address::

    kernel(rotors, state, params, noise, intensity, gain)

- ``state``: the effect's own per-vehicle memory (``state_size()`` values), kept across substeps;
- ``params``: :meth:`Nuisance.params` (``noise_scale`` already applied);
- ``noise``: ``noise_per_substep()`` standard normals drawn for this substep from the env's seeded
  stream (the effect never draws itself, so a seed gives the same flight whatever the batching);
- ``intensity``: (rotors,) how strongly each rotor feels a surface (|T/T_inf - 1| plus its wall
  torque coefficient), from the latest ray cast;
- ``gain``: (rotors,) thrust multipliers, 1 on entry; each effect multiplies its factor in. They
  scale every rotor's thrust and in-wall force.

The simulator runs the active effects in registration order (the wake first), and at each reset
calls :meth:`Nuisance.reset` with the vehicle's state slice and the env's generator. An effect is
active when its config says ``enabled: true`` (a user's effect is off until enabled).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Callable, ClassVar

import numpy as np

from ipe_gym.components import REGISTRY, Component, ComponentConfig, validate_config
from ipe_gym.kernels import NUISANCE_SIGNATURE, callback


class NuisanceConfig(ComponentConfig):
    """Config base of a nuisance effect: off unless enabled."""

    enabled: bool = False


class Nuisance(Component):
    """Base of every nuisance effect (module docstring). An instance is the effect of one simulator."""

    kind: ClassVar[str] = "nuisance"
    Config = NuisanceConfig
    section: ClassVar[tuple[str, ...] | None] = None  # None: ("nuisance", name)
    kernel: ClassVar[Callable]
    compiled: ClassVar[Any]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "kernel" in cls.__dict__:
            fn = cls.__dict__["kernel"]
            cls.compiled = callback(NUISANCE_SIGNATURE)(fn.__func__ if isinstance(fn, staticmethod) else fn)

    @classmethod
    def validate_component(cls) -> None:
        if "compiled" not in cls.__dict__:
            raise ValueError(f"nuisance effect '{cls.name}' needs a static method 'kernel'")
        if "enabled" not in cls.Config.model_fields:
            raise ValueError(f"nuisance effect '{cls.name}': its Config needs 'enabled' (derive it from NuisanceConfig)")

    @classmethod
    def config_path(cls) -> tuple[str, ...]:
        return cls.section or ("nuisance", cls.name)

    @classmethod
    def config_blocks(cls):
        yield cls.config_path(), cls.Config().model_dump()

    def __init__(self, config: ComponentConfig, *, noise_scale: float, timestep: float, rotors: int):
        self.config, self.noise_scale, self.timestep, self.rotors = config, noise_scale, timestep, rotors

    @property
    def active(self) -> bool:
        return bool(self.config.enabled)

    @property
    def address(self) -> int:
        return int(self.compiled.address)

    def state_size(self) -> int:
        return 0

    def noise_per_substep(self) -> int:
        return 0

    def params(self) -> np.ndarray:
        return np.zeros(0)

    def reset(self, state: np.ndarray, rng: np.random.Generator) -> None:
        """Vehicle state at a reset (a view of ``state_size()`` values); draw from ``rng`` only."""
        state[:] = 0.0


def section_of(config: Mapping[str, Any], path: tuple[str, ...]) -> Any:
    node: Any = config
    for part in path:
        node = node.get(part) if isinstance(node, Mapping) else None
    return node


@dataclass(frozen=True)
class NuisanceLayout:
    """Where each active effect's slices sit in the simulator's buffers (effect after effect): its
    parameters, its per-vehicle state, and its draws, all substeps of one effect together, starting
    at ``first_draw`` of a vehicle's noise row."""

    params: np.ndarray  # every effect's parameters, concatenated
    kernels: np.ndarray  # (effects,) int64 addresses
    param_start: np.ndarray  # (effects + 1,)
    state_start: np.ndarray  # (effects + 1,)
    noise_start: np.ndarray  # (effects,)
    noise_count: np.ndarray  # (effects,) draws per substep

    @classmethod
    def of(cls, effects: list[Nuisance], substeps: int, first_draw: int) -> NuisanceLayout:
        params = [effect.params() for effect in effects]
        counts = np.array([effect.noise_per_substep() for effect in effects], dtype=np.int64)
        return cls(params=np.concatenate([np.zeros(0), *params]),
                   kernels=np.array([effect.address for effect in effects], dtype=np.int64),
                   param_start=np.cumsum([0, *(p.size for p in params)]),
                   state_start=np.cumsum([0, *(effect.state_size() for effect in effects)]),
                   noise_start=first_draw + substeps * np.cumsum([0, *counts])[:-1],
                   noise_count=counts)

    @property
    def state_size(self) -> int:
        return int(self.state_start[-1])

    def draws(self, substeps: int) -> int:
        """Standard normals all effects take per vehicle and control step."""
        return int(substeps * self.noise_count.sum())


def make_nuisances(config: Mapping[str, Any], noise_scale: float, timestep: float, rotors: int) -> list[Nuisance]:
    """The active nuisance effects of a full config, in registration order."""
    out = []
    for _, cls in REGISTRY.items("nuisance"):
        path = cls.config_path()
        effect = cls(validate_config(cls.Config, section_of(config, path) or {}, ".".join(path)),
                     noise_scale=noise_scale, timestep=timestep, rotors=rotors)
        if effect.active:
            out.append(effect)
    return out
