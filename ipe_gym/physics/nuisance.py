"""Nuisance effects as components: what makes a real vehicle's signals messier than its physics.

A nuisance effect is a class of kind ``"nuisance"``: a ``name``, a ``Config`` (its block in the
config, at ``section``; ``("nuisance", name)`` unless it says otherwise), and a ``kernel`` that
runs every physics substep for each vehicle, compiled (like an IPE model's) to a C function the
simulator's loop calls through its address::

    kernel(rotors, state, params, noise, inputs, outputs)

- ``state``: the effect's own per-vehicle memory (``state_size()`` values), kept across substeps;
- ``params``: :meth:`Nuisance.params` (``noise_scale`` already applied);
- ``noise``: ``noise_per_substep()`` standard normals drawn for this substep from the env's seeded
  stream (the effect never draws itself, so a seed gives the same flight whatever the batching);
- ``inputs``: what the vehicle is doing, laid out as :class:`NuisanceIO` says (R = rotors):
  ``[0, R)`` each rotor's commanded thrust fraction T/T_max before any effect; ``[R, 2R)`` its
  actuator state (the thrust fraction it delivers now); ``[2R, 5R)`` how strongly it feels each
  surface, ``3 r + k`` for k = ground (``|T/T_inf - 1|``), ceiling (same), wall (its torque
  coefficient), from the latest ray cast; ``[5R, 5R + 9)`` the body-to-world rotation, row-major;
- ``outputs``: what the effects do, reset every substep, each effect composing its part in
  (multiplying factors, adding the rest): ``[0, R)`` thrust factor per rotor (1; scales the rotor's
  thrust and in-wall force); ``[R, 2R)`` motor response factor (1; the actuator moves this many
  times its nominal first-order step toward its target, so 1.2 is a motor 1.2 times as quick);
  ``[2R, 2R + 3)`` force on the body, world frame, N (0); ``[2R + 3, 2R + 6)`` torque about the
  centre of mass, world frame, N m (0); ``[2R + 6, 2R + 9)`` added to the accelerometer, body
  frame, m/s^2 (0); ``[2R + 9, 2R + 12)`` added to the gyro, body frame, rad/s (0). The IMU terms
  of a substep are what the IMU reads at its next sample.

The simulator runs the active effects in registration order (the wake first), and at each reset
calls :meth:`Nuisance.reset` with the vehicle's state slice and the env's generator. The reset's
trim then runs the kernels on a copy of the state in which :meth:`Nuisance.hold_steady` has set what
fluctuates to its mean, so a vehicle starts balanced against the effect's steady part. An effect is
active when its config says ``enabled: true`` (a user's effect is off until enabled). ``noise_scale``
scales every effect's randomness: each effect applies it in :meth:`Nuisance.params` and
:meth:`Nuisance.reset` (its spreads and intensities times ``noise_scale``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, Generic, TypeVar

import numpy as np

from ipe_gym.components import REGISTRY, Component, ComponentConfig, validate_config
from ipe_gym.config import checked_noise_scale
from ipe_gym.kernels import NUISANCE_SIGNATURE, call_nuisance, callback, kernel


@dataclass(frozen=True)
class VehicleContext:
    """What an effect may need to know of the vehicle it acts on."""

    timestep: float  # s, one physics substep
    rotors: int
    mass: float  # kg
    gravity: float  # m/s^2, magnitude
    motor_time_constant: float  # s, the actuators' nominal first-order lag
    hover_fraction: float  # T/T_max of each rotor in a level hover


# The blocks of a kernel's ``inputs`` and ``outputs`` (module docstring): where each starts, as
# (per rotor, fixed) so that the offset is per_rotor * rotors + fixed. The one layout the simulator's
# loop, its state, the reset's trim and NuisanceIO read. (An effect's own kernel is a C function that
# calls nothing compiled elsewhere, so it spells the same offsets in its arithmetic.)
IN_ACTUATOR, IN_INTENSITY, IN_ROTATION, N_INPUTS = (1, 0), (2, 0), (5, 0), (5, 9)
OUT_RESPONSE, OUT_FORCE, OUT_TORQUE, OUT_ACC, OUT_GYRO, N_OUTPUTS = (1, 0), (2, 0), (2, 3), (2, 6), (2, 9), (2, 12)


@kernel(inline="always")
def at(block: tuple[int, int], rotors: int) -> int:
    """Where ``block`` (one of the IN_* and OUT_* pairs) starts for ``rotors`` rotors."""
    return block[0] * rotors + block[1]


@kernel(inline="always")
def fill_inputs(
    rotors: int,
    fraction: np.ndarray,
    actuator: np.ndarray,
    intensity: np.ndarray,
    rotation: np.ndarray,
    inputs: np.ndarray,
) -> None:
    """One vehicle's inputs block: thrust fractions (rotors,), actuator states (rotors,), intensities
    (rotors, 3) and its body-to-world rotation (9,)."""
    for r in range(rotors):
        inputs[r], inputs[at(IN_ACTUATOR, rotors) + r] = fraction[r], actuator[r]
        for k in range(3):
            inputs[at(IN_INTENSITY, rotors) + 3 * r + k] = intensity[r, k]
    for k in range(9):
        inputs[at(IN_ROTATION, rotors) + k] = rotation[k]


@kernel(inline="always")
def neutral_outputs(rotors: int, outputs: np.ndarray) -> None:
    """The outputs of no effect: factors 1, forces, torques and IMU terms 0."""
    for k in range(outputs.shape[0]):
        outputs[k] = 1.0 if k < at(OUT_FORCE, rotors) else 0.0


@dataclass(frozen=True)
class NuisanceIO:
    """The blocks of a kernel's ``inputs`` and ``outputs`` for ``rotors`` rotors, as slices (module docstring)."""

    rotors: int

    @property
    def n_inputs(self) -> int:
        return at(N_INPUTS, self.rotors)

    @property
    def n_outputs(self) -> int:
        return at(N_OUTPUTS, self.rotors)

    def fraction(self) -> slice:
        return slice(0, at(IN_ACTUATOR, self.rotors))

    def actuator(self) -> slice:
        return slice(at(IN_ACTUATOR, self.rotors), at(IN_INTENSITY, self.rotors))

    def intensity(self) -> slice:  # (rotors, 3) once reshaped
        return slice(at(IN_INTENSITY, self.rotors), at(IN_ROTATION, self.rotors))

    def rotation(self) -> slice:
        return slice(at(IN_ROTATION, self.rotors), at(N_INPUTS, self.rotors))

    def gain(self) -> slice:
        return slice(0, at(OUT_RESPONSE, self.rotors))

    def response(self) -> slice:
        return slice(at(OUT_RESPONSE, self.rotors), at(OUT_FORCE, self.rotors))

    def force(self) -> slice:
        return slice(at(OUT_FORCE, self.rotors), at(OUT_TORQUE, self.rotors))

    def torque(self) -> slice:
        return slice(at(OUT_TORQUE, self.rotors), at(OUT_ACC, self.rotors))

    def acc(self) -> slice:
        return slice(at(OUT_ACC, self.rotors), at(OUT_GYRO, self.rotors))

    def gyro(self) -> slice:
        return slice(at(OUT_GYRO, self.rotors), at(N_OUTPUTS, self.rotors))

    def neutral_outputs(self) -> np.ndarray:
        out = np.zeros(self.n_outputs)
        neutral_outputs(self.rotors, out)
        return out


class NuisanceConfig(ComponentConfig):
    """Config base of a nuisance effect: off unless enabled."""

    enabled: bool = False


#: an effect's own Config
NuisanceConfigT = TypeVar("NuisanceConfigT", bound=NuisanceConfig)


class Nuisance(Component, Generic[NuisanceConfigT]):
    """Base of every nuisance effect (module docstring). An instance is the effect of one simulator;
    a typed subclass names its Config as the parameter (``class Battery(Nuisance[BatteryConfig])``)."""

    kind: ClassVar[str] = "nuisance"
    Config = NuisanceConfig
    section: ClassVar[tuple[str, ...] | None] = None  # None: ("nuisance", name)
    kernel: ClassVar[Callable[..., None]]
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
            raise ValueError(
                f"nuisance effect '{cls.name}': its Config needs 'enabled' (derive it from NuisanceConfig)"
            )

    @classmethod
    def config_path(cls) -> tuple[str, ...]:
        return cls.section or ("nuisance", cls.name)

    @classmethod
    def config_blocks(cls) -> Iterator[tuple[tuple[str, ...], dict[str, Any]]]:
        yield cls.config_path(), cls.Config().model_dump()

    def __init__(self, config: NuisanceConfigT, *, noise_scale: float, vehicle: VehicleContext) -> None:
        self.config, self.noise_scale, self.vehicle = config, checked_noise_scale(noise_scale), vehicle
        self.timestep, self.rotors = vehicle.timestep, vehicle.rotors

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

    def hold_steady(self, state: np.ndarray) -> None:
        """Set, in a copy of one vehicle's state, what fluctuates faster than the position loop settles
        (about 1.5 s) to its mean: a reset trims against the rest (:mod:`ipe_gym.sim_trim`). A trim
        against a draw that is gone within a second would preload the integrators with an error they
        then take seconds to unwind. Default: the whole state is steady (a payload, a motor)."""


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
        return cls(
            params=np.concatenate([np.zeros(0), *params]),
            kernels=np.array([effect.address for effect in effects], dtype=np.int64),
            param_start=np.cumsum([0, *(p.size for p in params)]),
            state_start=np.cumsum([0, *(effect.state_size() for effect in effects)]),
            noise_start=first_draw + substeps * np.cumsum([0, *counts])[:-1],
            noise_count=counts,
        )

    @property
    def state_size(self) -> int:
        return int(self.state_start[-1])

    def draws(self, substeps: int) -> int:
        """Standard normals all effects take per vehicle and control step."""
        return int(substeps * self.noise_count.sum())


def make_nuisances(config: Mapping[str, Any], noise_scale: float, vehicle: VehicleContext) -> list[Nuisance]:
    """The active nuisance effects of a full config, in registration order."""
    out = []
    for _, cls in REGISTRY.items("nuisance"):
        path = cls.config_path()
        effect = cls(
            validate_config(cls.Config, section_of(config, path) or {}, ".".join(path)),
            noise_scale=noise_scale,
            vehicle=vehicle,
        )
        if effect.active:
            out.append(effect)
    return out


@kernel
def run_nuisances(
    kernels: np.ndarray,
    rotors: int,
    state: np.ndarray,
    state_start: np.ndarray,
    params: np.ndarray,
    param_start: np.ndarray,
    noise: np.ndarray,
    noise_start: np.ndarray,
    noise_count: np.ndarray,
    j: int,
    inputs: np.ndarray,
    outputs: np.ndarray,
) -> None:
    """One vehicle's effects for substep j: neutral outputs, then each kernel in turn (module docstring)."""
    neutral_outputs(rotors, outputs)
    for e in range(kernels.shape[0]):
        draws = noise_start[e] + noise_count[e] * j
        call_nuisance(
            kernels[e],
            rotors,
            state[state_start[e] : state_start[e + 1]],
            params[param_start[e] : param_start[e + 1]],
            noise[draws : draws + noise_count[e]],
            inputs,
            outputs,
        )
