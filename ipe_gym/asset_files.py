"""Where the shipped MJCF and YAML files are, in a source checkout or an installed wheel."""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def asset_root() -> Path:
    """Folder holding ``vehicles/`` and ``scenes/`` (the package ``ipe_gym.assets``)."""
    return Path(str(resources.files("ipe_gym.assets")))


def _names(folder: str, suffix: str) -> list[str]:
    return sorted(p.stem for p in (asset_root() / folder).glob(f"*{suffix}"))


def scene_names() -> list[str]:
    """Names of the shipped scenes (``assets/scenes/<name>.yaml``)."""
    return _names("scenes", ".yaml")


def scene_file(name_or_path: str | Path) -> Path:
    """A shipped scene by name, or a path to a user's scene YAML."""
    text = str(name_or_path)
    if text in scene_names():
        return asset_root() / "scenes" / f"{text}.yaml"
    path = Path(text).expanduser()
    if path.suffix in (".yaml", ".yml"):
        if not path.is_file():
            raise FileNotFoundError(f"scene file {path} does not exist")
        return path
    raise ValueError(f"unknown scene {text!r}; shipped scenes: {', '.join(scene_names())}, or a path to a .yaml file")
