"""Vehicles as components: an MJCF model plus the config keys in which it differs from the shared
base (``assets/vehicles/base.yaml``, the paper's robot cf134).

A vehicle is a class of kind ``"vehicle"`` with a ``name`` (what ``config={"vehicle": ...}`` and
the scene YAMLs call it), its MJCF as ``mjcf`` (a path) or ``mjcf_xml`` (the text; rigid body,
rotors as sites ``rotor1..N`` with disks ``rotor_disk1..N`` and actuators ``motor1..N``, N >= 4:
the rotor count comes from here), and ``overrides()``, the
config keys it changes (same keys and kinds as the base; unknown keys are refused, naming the
dotted key). The shipped vehicles are the ``<name>.yaml`` and ``<name>.xml`` pairs of
``assets/vehicles``, registered when this module is imported. A user's::

    class Heavy(Vehicle):
        name, mjcf = "heavy", Path("heavy.xml")
        @classmethod
        def overrides(cls):
            return {"motor": {"max_thrust": 9.0}}
    register(Heavy)
"""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Any, ClassVar

import mujoco

from ipe_gym.asset_files import asset_root
from ipe_gym.components import REGISTRY, Component, ComponentConfig, register
from ipe_gym.config import load_yaml

BASE_NAME = "base"  # assets/vehicles/base.yaml: the defaults every vehicle starts from


class Vehicle(Component):
    """Base of every vehicle (module docstring)."""

    kind: ClassVar[str] = "vehicle"
    mjcf: ClassVar[Path | None] = None
    mjcf_xml: ClassVar[str | None] = None
    Config = ComponentConfig  # a vehicle has no block of its own: it *is* the config's defaults

    @classmethod
    def spec(cls) -> mujoco.MjSpec:
        """A fresh MjSpec of the vehicle (the scene builder adds the obstacles to it)."""
        if cls.mjcf_xml is not None:
            return mujoco.MjSpec.from_string(cls.mjcf_xml)
        return mujoco.MjSpec.from_file(str(cls.mjcf))

    @classmethod
    def source(cls) -> Path:
        """The file the vehicle comes from: its MJCF, or the Python file that defines it."""
        if cls.mjcf is not None:
            return Path(cls.mjcf)
        try:
            return Path(inspect.getsourcefile(cls) or ".")
        except TypeError:  # a class of a file run with runpy: its module is not importable
            for member in vars(cls).values():
                code = getattr(getattr(member, "__func__", member), "__code__", None)
                if code is not None:
                    return Path(code.co_filename)
            return Path(".")

    @classmethod
    def overrides_file(cls) -> Path:
        """Where its overrides are written (for error messages)."""
        return cls.source()

    @classmethod
    def overrides(cls) -> dict[str, Any]:
        """The config keys this vehicle sets differently from the base (a fresh dict)."""
        return {}

    @classmethod
    def presets(cls) -> dict[str, dict[str, Any]]:
        """Its realism presets besides ``ideal`` (the base itself): name -> config overrides."""
        return {}

    @classmethod
    def validate_component(cls) -> None:
        if cls.mjcf_xml is None and (cls.mjcf is None or not Path(cls.mjcf).is_file()):
            raise ValueError(f"vehicle '{cls.name}': its MJCF {cls.mjcf} does not exist")
        if cls.mjcf_xml is not None and cls.mjcf is not None:
            raise ValueError(f"vehicle '{cls.name}': give its MJCF as 'mjcf' or as 'mjcf_xml', not both")


def base_file() -> Path:
    return asset_root() / "vehicles" / f"{BASE_NAME}.yaml"


def base_config() -> dict[str, Any]:
    """The shared defaults (``assets/vehicles/base.yaml``), a fresh dict."""
    return load_yaml(base_file())


class ShippedVehicle(Vehicle):
    """A vehicle of ``assets/vehicles``: ``<name>.xml``, ``<name>.yaml`` (overrides), ``<name>.md``."""

    mjcf: ClassVar[Path]  # always a file: _register_shipped sets it

    @classmethod
    def overrides(cls) -> dict[str, Any]:
        return load_yaml(cls.overrides_file())

    @classmethod
    def overrides_file(cls) -> Path:
        return cls.mjcf.with_suffix(".yaml")

    @classmethod
    def presets_file(cls) -> Path:
        return cls.mjcf.with_suffix(".realism.yaml")

    @classmethod
    def presets(cls) -> dict[str, dict[str, Any]]:
        path = cls.presets_file()
        presets = load_yaml(path) if path.is_file() else {}
        for name, block in presets.items():
            if not isinstance(block, dict):
                raise ValueError(f"{path}: preset '{name}' must be a mapping of config overrides")
        return presets


def _register_shipped() -> None:
    folder = asset_root() / "vehicles"
    for path in sorted(folder.glob("*.yaml")):
        if path.stem == BASE_NAME or "." in path.stem:  # <name>.realism.yaml holds a vehicle's presets
            continue
        register(
            type(
                f"Vehicle_{path.stem}",
                (ShippedVehicle,),
                {"name": path.stem, "mjcf": path.with_suffix(".xml"), "__doc__": f"The shipped vehicle {path.stem}."},
            )
        )


def vehicle(name: Any) -> type[Vehicle]:
    """The registered vehicle ``name``; ValueError naming the choices otherwise."""
    return REGISTRY.get("vehicle", name, "vehicle")


_register_shipped()
