"""Configuration: shipped YAML defaults, user overrides, and validation that names the bad key.

A full configuration is the shared vehicle defaults (``assets/vehicles/base.yaml``) with the
vehicle's own overrides (:mod:`ipe_gym.vehicles`) and the scene's YAML under the key ``scene``.
Users override any subset with a dict or a YAML file; every key of an override must exist in the
defaults and keep its kind (number, string, bool, list, mapping).
"""

from __future__ import annotations

import copy
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from ipe_gym.asset_files import scene_file
from ipe_gym.components import REGISTRY

ConfigSource = str | Path | Mapping[str, Any] | None
# the top-level keys a scene YAML may hold (README, "Configuration")
SCENE_KEYS = ("vehicle", "arena", "start", "goals", "task", "route", "obstacles", "layout")


def _scene_label(scene: ConfigSource) -> str:
    if scene is None:
        return "none given"
    return "given as a mapping" if isinstance(scene, Mapping) else str(scene_file(scene))


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping with ``yaml.safe_load``; clear errors for a missing file or a non-mapping."""
    path = Path(path).expanduser()
    if path.is_dir():
        raise IsADirectoryError(f"config file {path} is a folder; give a YAML file")
    if not path.is_file():
        raise FileNotFoundError(f"config file {path} does not exist")
    with path.open("r", encoding="utf-8") as stream:
        try:
            data = yaml.safe_load(stream)
        except yaml.YAMLError as exc:
            raise ValueError(f"{path} is not valid YAML: {exc}") from exc
        except UnicodeDecodeError:  # e.g. a dataset given for a config
            raise ValueError(f"{path} is not a YAML file (not UTF-8 text)") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f"{path} must hold a mapping at its top level, found {type(data).__name__}")
    return data


def as_mapping(source: ConfigSource) -> dict[str, Any]:
    """A config given as None, a mapping, or a path to a YAML file, as a fresh dict."""
    if source is None:
        return {}
    if isinstance(source, Mapping):
        return copy.deepcopy(dict(source))
    if not isinstance(source, (str, os.PathLike)):
        raise TypeError(f"config must be a mapping, a path to a YAML file or None, got {type(source).__name__}")
    return load_yaml(source)


def _kind(value: Any) -> str:
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, (int, float)):
        return "number"
    if isinstance(value, str):
        return "string"
    if isinstance(value, (list, tuple)):
        return "list"
    if isinstance(value, Mapping):
        return "mapping"
    if value is None:
        return "null"
    return type(value).__name__


def check_finite(value: Any, key: str) -> None:
    """ValueError naming ``key`` if ``value`` (a number or a nested list of numbers) is NaN or infinite."""
    if isinstance(value, bool):
        return
    if isinstance(value, (int, float)):
        if not math.isfinite(value):
            raise ValueError(f"config key '{key}' must be finite, got {value}")
    elif isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            check_finite(item, f"{key}[{i}]")
    elif isinstance(value, Mapping):
        for sub, item in value.items():
            check_finite(item, f"{key}.{sub}")


def merge(defaults: Mapping[str, Any], override: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Deep-merge ``override`` into a copy of ``defaults``.

    Raises ValueError naming the dotted key when a key is unknown, when a value changes kind, when a
    list of numbers changes length, or when a number is NaN or infinite. Lists replace lists whole.
    """
    merged = copy.deepcopy(dict(defaults))
    for key, value in override.items():
        dotted = f"{prefix}{key}"
        if key not in merged:
            known = ", ".join(sorted(str(k) for k in merged)) or "none"
            raise ValueError(f"unknown config key '{dotted}' (known keys here: {known})")
        base = merged[key]
        base_kind, kind = _kind(base), _kind(value)
        if base_kind == "mapping":
            if kind != "mapping":
                raise ValueError(f"config key '{dotted}' must be a mapping, got {value!r}")
            merged[key] = merge(base, value, prefix=f"{dotted}.")
            continue
        if base_kind != kind and base_kind != "null":
            raise ValueError(f"config key '{dotted}' must be a {base_kind}, got {value!r}")
        if base_kind == "list" and base and all(_kind(v) == "number" for v in base) and len(value) != len(base):
            raise ValueError(f"config key '{dotted}' must have {len(base)} numbers, got {len(value)}")
        check_finite(value, dotted)
        merged[key] = copy.deepcopy(value)
    return merged


def build_config(scene: ConfigSource, config: ConfigSource = None) -> dict[str, Any]:
    """The full configuration of an env: vehicle defaults, the scene, then the user's overrides.

    Args:
        scene: a shipped scene name (``"ceiling"``), a path to a scene YAML, or a scene mapping.
        config: overrides as a mapping or a YAML path. ``{"vehicle": "quad1250"}`` swaps the vehicle
            (and with it every vehicle default); ``{"scene": {...}}`` overrides scene keys.
    """
    if scene is None:
        raise ValueError("no scene: give a shipped scene name, a path to a scene YAML or a mapping")
    scene_cfg = as_mapping(scene if isinstance(scene, Mapping) else scene_file(scene))
    overrides = as_mapping(config)
    vehicle = overrides.pop("vehicle", None) or scene_cfg.get("vehicle")
    if not isinstance(vehicle, str):
        raise ValueError("config key 'vehicle' must name a vehicle (the scene YAML or the override sets it)")
    defaults = vehicle_defaults(vehicle)
    scene_cfg["vehicle"] = vehicle
    for required in ("arena", "start", "obstacles"):
        if required not in scene_cfg:
            raise ValueError(f"scene is missing the key 'scene.{required}'")
    for key in scene_cfg:
        if key not in SCENE_KEYS:
            raise ValueError(
                f"unknown config key 'scene.{key}' in the scene {_scene_label(scene)} "
                f"(known keys here: {', '.join(SCENE_KEYS)})"
            )
    scene_cfg.setdefault("goals", [])
    scene_cfg.setdefault("route", [])
    scene_cfg.setdefault("task", None)
    defaults["vehicle"] = vehicle
    defaults["scene"] = {k: v for k, v in scene_cfg.items() if k != "vehicle"}
    defaults = apply_realism(defaults, vehicle, overrides.get("realism", defaults.get("realism", IDEAL)))
    check_finite(defaults, "defaults")
    return merge(defaults, overrides)


IDEAL = "ideal"  # the realism preset that is base.yaml itself: the wake and nothing else


def apply_realism(defaults: dict[str, Any], vehicle_name: str, preset: Any) -> dict[str, Any]:
    """``defaults`` with the vehicle's realism ``preset`` merged in (``ideal``: unchanged)."""
    from ipe_gym.vehicles import vehicle

    component = vehicle(vehicle_name)
    presets = component.presets()
    if preset != IDEAL and preset not in presets:
        raise ValueError(
            f"config key 'realism' must be one of {', '.join([IDEAL, *sorted(presets)])} for the "
            f"vehicle '{vehicle_name}', got {preset!r}"
        )
    if preset == IDEAL:
        return defaults
    try:
        return merge(defaults, presets[preset])
    except ValueError as exc:
        raise ValueError(f"vehicle '{vehicle_name}', realism preset '{preset}': {exc}") from None


def vehicle_defaults(name: Any) -> dict[str, Any]:
    """The base config with the blocks of every registered component, then the vehicle's overrides."""
    from ipe_gym.vehicles import base_config, vehicle  # vehicles reads its YAML with load_yaml

    component = vehicle(name)
    defaults = base_config()
    add_component_blocks(defaults)
    try:
        return merge(defaults, component.overrides())
    except ValueError as exc:
        raise ValueError(f"vehicle '{name}' ({component.overrides_file()}): {exc}") from None


def add_component_blocks(defaults: dict[str, Any]) -> None:
    """Put the default block of every registered component (``proximity.ground.<model>``, ...)
    into ``defaults`` where the YAML has none, so overrides may set any registered component's
    parameters. Blocks the YAML states keep their values."""
    for path, block in REGISTRY.config_blocks():
        parent = defaults
        for part in path[:-1]:
            parent = parent.setdefault(part, {})
            if not isinstance(parent, dict):
                break
        else:
            parent.setdefault(path[-1], copy.deepcopy(block))


def checked_noise_scale(value: Any) -> float:
    """The config's ``noise_scale`` (multiplies every sensor and wake standard deviation), >= 0."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value < math.inf:
        raise ValueError(f"config key 'noise_scale' must be a finite number >= 0, got {value!r}")
    return float(value)


def positive(value: Any, key: str, allow_zero: bool = False) -> float:
    """The number ``value`` as a float, or ValueError naming ``key`` if it is not (strictly) positive."""
    number = float(value)
    if not math.isfinite(number) or number < 0 or (number == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"config key '{key}' must be {bound}, got {value!r}")
    return number


def choice(value: Any, key: str, options: Mapping[str, Any] | list[str]) -> str:
    """``value`` if it is one of ``options``, else ValueError naming ``key`` and the options."""
    if value not in options:
        raise ValueError(f"config key '{key}' must be one of {', '.join(sorted(options))}, got {value!r}")
    return value


def refuse_given(options: Mapping[str, bool] | None, mode: str, reason: str) -> None:
    """ValueError naming every option of ``options`` (flag -> whether it was given) that was given,
    none of which applies in ``mode`` (e.g. ``"--pilot"``), for ``reason``."""
    given = [flag for flag, was_given in (options or {}).items() if was_given]
    if given:
        verb = "does" if len(given) == 1 else "do"
        raise ValueError(f"{', '.join(given)} {verb} not apply with {mode}: {reason}")
