"""The procedural layouts' configuration: ``scene.layout``, its splits and motifs, its checks, and
the env arguments (``layout_split``, ``difficulty``) written into it. The generator that draws
layouts from it is :mod:`ipe_gym.layouts`; a command can validate a layout config here without
compiling a scene.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Literal, get_args

from pydantic import Field

from ipe_gym.components import ComponentConfig, NonNegative, Positive, validate_config
from ipe_gym.config import ConfigSource, as_mapping, build_config
from ipe_gym.scene import arena_bounds

Split = Literal["train", "test"]
SPLITS: tuple[str, ...] = get_args(Split)
Motif = Literal["ramp", "ceiling", "ceiling_feature", "wall", "corner"]
MOTIFS: tuple[Motif, ...] = get_args(Motif)
# each motif: the pool's obstacle type it places, and how many of them
MOTIF_NEEDS: dict[Motif, tuple[str, int]] = {
    "ramp": ("ramp", 1),
    "ceiling": ("ceiling", 1),
    "ceiling_feature": ("ceiling_feature", 1),
    "wall": ("wall", 1),
    "corner": ("wall", 2),
}
POOL_TYPES = tuple(dict.fromkeys(kind for kind, _ in MOTIF_NEEDS.values()))


class Level(ComponentConfig):
    """One step of the ``difficulty`` knob."""

    obstacles: tuple[int, int] = Field(description="least and most obstacles in a layout, 1 to 4")
    clearance: Positive  # m, start and goal from every obstacle (vehicle geoms to obstacle geoms)
    max_slope: Positive  # rise over run of the steepest ramp of the pool a layout may use
    wall_angle: tuple[Positive, Positive]  # deg, range of the angle between a wall and the line it crosses


class LayoutConfig(ComponentConfig):
    """``scene.layout``."""

    split: Split = "test"
    difficulty: int = Field(1, ge=0)  # index into ``levels``
    motifs: tuple[Motif, ...] = Field(MOTIFS, min_length=1)
    levels: list[Level]
    margin: Positive = 0.3  # m, start and goal from the arena's ends along x
    lateral: NonNegative = 0.6  # m, start and goal lie within |y| <= lateral
    spacing: NonNegative = 0.3  # m, between the geoms of different obstacles
    attempts: int = Field(500, ge=1)  # draws before giving up on an id


def layout_config(config: Mapping[str, Any]) -> LayoutConfig:
    """``scene.layout`` of a full config, validated; ValueError naming the key (what the generator
    checks without building the scene, so a command can refuse a mistake before it starts)."""
    scene_cfg = config["scene"]
    c = validate_config(LayoutConfig, scene_cfg["layout"], "scene.layout")
    if c.difficulty >= len(c.levels):
        raise ValueError(
            f"config key 'scene.layout.difficulty' must be below the number of levels "
            f"({len(c.levels)}), got {c.difficulty}"
        )
    for k, level in enumerate(c.levels):
        low, high = level.obstacles
        if not 1 <= low <= high <= 4:
            raise ValueError(
                f"config key 'scene.layout.levels[{k}].obstacles' must be [least, most] with "
                f"1 <= least <= most <= 4, got {[low, high]}"
            )
        if level.wall_angle[0] > level.wall_angle[1] or level.wall_angle[1] >= 90:
            raise ValueError(
                f"config key 'scene.layout.levels[{k}].wall_angle' must be [low, high] degrees "
                f"with low <= high < 90, got {list(level.wall_angle)}"
            )
    arena_low, arena_high = arena_bounds(scene_cfg)
    if 2 * c.margin >= arena_high[0] - arena_low[0] or c.lateral > min(-arena_low[1], arena_high[1]):
        raise ValueError(
            "config keys 'scene.layout.margin' and 'scene.layout.lateral' must leave room in the arena "
            f"(x from {arena_low[0]:g} to {arena_high[0]:g} m, y from {arena_low[1]:g} to "
            f"{arena_high[1]:g} m), got margin "
            f"{c.margin:g} m and lateral {c.lateral:g} m"
        )
    return c


def build_env_config(
    scene: ConfigSource, config: ConfigSource, layout_split: str | None, difficulty: int | None
) -> dict[str, Any]:
    """:func:`ipe_gym.config.build_config` with the env arguments ``layout_split`` and ``difficulty``
    written into ``scene.layout``; ValueError if they are given for a scene without a layout."""
    built = build_config(scene, config)
    if layout_split is None and difficulty is None:
        return built
    if built["scene"].get("layout") is None:
        raise ValueError(
            "layout_split and difficulty apply to a scene with a procedural layout ('scene.layout', "
            "e.g. IPEProcedural-v0); this scene has none"
        )
    if layout_split is not None and layout_split not in SPLITS:
        raise ValueError(f"layout_split must be one of {', '.join(SPLITS)}, got {layout_split!r}")
    choice = {k: v for k, v in (("split", layout_split), ("difficulty", difficulty)) if v is not None}
    overrides = as_mapping(config)
    scene_overrides = dict(overrides.get("scene") or {})
    scene_overrides["layout"] = {**dict(scene_overrides.get("layout") or {}), **choice}
    return build_config(scene, {**overrides, "scene": scene_overrides})
