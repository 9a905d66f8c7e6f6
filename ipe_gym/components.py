"""The one registry of components: vehicles, obstacle types, IPE models, observation channels,
nuisance effects and avoidance policies.

A component is a class with a ``kind`` (one of :data:`KINDS`), a ``name`` (what configs and the
CLI call it) and a ``Config``: a pydantic model of its config section, unknown keys forbidden.
Whatever else it carries depends on its kind and is documented by the kind's base class (a
compiled kernel for an IPE model, MJCF builder and drawing geometry for an obstacle, ...). Every
consumer (simulator, envs, collector, features, RL encoder, benchmark, plots, CLI) reads the lists
it needs from here, so adding a component is one class plus one call::

    from ipe_gym.components import register
    register(Pillar)          # Pillar.kind == "obstacle", Pillar.name == "pillar"

This module is the bottom of the package: it imports nothing of ipe_gym, so every layer may use it.
The built-in components of a kind register themselves when the module of the kind's base class is
imported (``ipe_gym.physics.proximity`` for IPE models, ``ipe_gym.obstacles`` for obstacles, ...).
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping
from typing import Annotated, Any, ClassVar, TypeVar

from pydantic import BaseModel, ConfigDict, Field, ValidationError

#: the component kinds, each with its base class
KINDS = ("vehicle", "obstacle", "ipe_model", "channel", "nuisance", "policy")
# besides identifiers, names as a command line spells them (the policy 'pf-oracle')
_CLI_NAME = re.compile(r"[a-z][a-z0-9_-]*")

# the number types configs are made of (NaN and infinity are always refused)
Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Vec2 = tuple[Finite, Finite]
Vec3 = tuple[Finite, Finite, Finite]


class ComponentConfig(BaseModel):
    """Base of every component's config: unknown keys are errors, instances are immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True, arbitrary_types_allowed=True)


#: The Config of one component type, which validate_config returns and generic bases take as parameter.
ConfigT = TypeVar("ConfigT", bound=ComponentConfig)


def _dotted(key: str, loc: tuple[Any, ...]) -> str:
    out = key
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def validate_config(model: type[ConfigT], data: Any, key: str) -> ConfigT:
    """``data`` validated by ``model``; a ValueError naming the dotted config key otherwise.

    ``key`` is where ``data`` sits in the full config (``"proximity.ground.exponential"``); the
    error adds the path inside it, e.g. ``config key 'scene.obstacles[2].size[1]' must be > 0``.
    """
    if isinstance(data, model):
        return data
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ValueError(f"config key '{key}' must be a mapping, got {data!r}")
    try:
        return model.model_validate(dict(data))
    except ValidationError as exc:
        first = exc.errors()[0]
        dotted = _dotted(key, tuple(first["loc"]))
        if first["type"] == "extra_forbidden":
            known = ", ".join(sorted(model.model_fields))
            where = f"known keys here: {known}" if known else f"'{key}' takes no settings"
            raise ValueError(f"unknown config key '{dotted}' ({where})") from None
        if first["type"] == "missing" and first["loc"] and isinstance(first["loc"][-1], int):
            raise ValueError(f"config key '{_dotted(key, tuple(first['loc'][:-1]))}' has too few items") from None
        if first["type"] == "missing":
            raise ValueError(f"config key '{dotted}' is required") from None
        message = first["msg"]
        message = message[0].lower() + message[1:] if message else message
        raise ValueError(f"config key '{dotted}': {message}, got {first.get('input')!r}") from None


class Registry:
    """Components by kind and name. One instance, :data:`REGISTRY`, serves the whole package."""

    def __init__(self) -> None:
        self._by_kind: dict[str, dict[str, type]] = {kind: {} for kind in KINDS}

    def register(self, component: type, *, replace: bool = False) -> type:
        """Add ``component`` under its ``kind`` and ``name``; returns it, so it can decorate a class.

        A second component of the same kind and name is an error unless ``replace`` is True (a user
        may swap a built-in on purpose, never by a typo)."""
        kind, name = getattr(component, "kind", None), getattr(component, "name", None)
        if kind not in self._by_kind:
            raise ValueError(f"{component!r} needs a class attribute 'kind', one of {', '.join(KINDS)}; got {kind!r}")
        if not isinstance(name, str) or not (name.isidentifier() or _CLI_NAME.fullmatch(name)):
            raise ValueError(
                f"{component!r} needs a class attribute 'name' that is an identifier or lower-case "
                f"words joined by '-' (like 'pf-oracle'), got {name!r}"
            )
        config = getattr(component, "Config", None)
        if not (isinstance(config, type) and issubclass(config, ComponentConfig)):
            raise ValueError(f"{kind} '{name}' needs a class attribute 'Config', a subclass of ComponentConfig")
        known = self._by_kind[kind]
        # a kind whose components come in families (IPE models: thrust ratio, wall) may key them by
        # family and name, so two families can each have e.g. a "none"
        key = getattr(component, "registry_key", None) or name
        if key in known and known[key] is not component and not replace:
            raise ValueError(
                f"a {kind} named '{key}' is already registered ({known[key].__module__}."
                f"{known[key].__qualname__}); pass replace=True to swap it"
            )
        validate = getattr(component, "validate_component", None)
        if validate is not None:
            validate()
        blocks = getattr(component, "config_blocks", None)
        if blocks is not None:  # its defaults become config defaults: every field needs one
            try:
                list(blocks())
            except ValidationError as exc:
                missing = ", ".join(str(e["loc"][0]) for e in exc.errors() if e["type"] == "missing")
                raise ValueError(
                    f"{kind} '{name}': every field of its Config needs a default (they are the "
                    f"config's defaults); missing for {missing}"
                ) from None
        known[key] = component
        return component

    def get(self, kind: str, name: Any, key: str | None = None) -> type[Any]:
        """The component ``name`` of ``kind``; ValueError naming ``key`` and the choices otherwise.

        Typed ``type[Any]``: the kinds' base classes differ, so the caller names the one it expects."""
        known = self._known(kind)
        if name not in known:
            where = f"config key '{key}'" if key else f"{kind}"
            raise ValueError(f"{where} must be one of {', '.join(sorted(known))}, got {name!r}")
        return known[name]

    def names(self, kind: str) -> tuple[str, ...]:
        """Names of the registered components of ``kind``, in registration order."""
        return tuple(self._known(kind))

    def items(self, kind: str) -> Iterator[tuple[str, type[Any]]]:
        """(name, component) of every registered component of ``kind``, in registration order."""
        return iter(list(self._known(kind).items()))

    def config_blocks(self) -> Iterator[tuple[tuple[str, ...], dict[str, Any]]]:
        """(path, defaults) of every config block a registered component owns, e.g.
        (("proximity", "ground", "linear"), {"slope": 0.1}) for an IPE model. The config builder
        adds them to the defaults, so a user's component is configurable like a built-in without
        editing any YAML. A component declares them with a classmethod ``config_blocks()``."""
        for kind in KINDS:
            for component in list(self._by_kind[kind].values()):
                blocks = getattr(component, "config_blocks", None)
                if blocks is not None:
                    yield from blocks()

    def unregister(self, kind: str, name: str) -> None:
        """Remove a component (tests use this to leave the registry as they found it)."""
        self._known(kind).pop(name, None)

    def _known(self, kind: str) -> dict[str, type]:
        if kind not in self._by_kind:
            raise ValueError(f"unknown component kind {kind!r}; kinds: {', '.join(KINDS)}")
        return self._by_kind[kind]


#: the registry of the whole package
REGISTRY = Registry()
register = REGISTRY.register
get = REGISTRY.get
names = REGISTRY.names


class Component:
    """Base of every component class (``kind``, ``name`` and ``Config`` are set by subclasses)."""

    kind: ClassVar[str]
    name: ClassVar[str]
    Config: ClassVar[type[ComponentConfig]] = ComponentConfig
