"""The obstacle component: what one obstacle type of ``scene.obstacles`` must say about itself.

An obstacle type is a class deriving from :class:`Obstacle` with

- ``name``: the ``type`` a scene YAML gives it;
- ``Config``: its keys (a :class:`ipe_gym.components.ComponentConfig`, unknown keys refused; a
  movable type derives it from :class:`MovableConfig`, which adds ``jitter``);
- ``movable``: whether it is a mocap body the env may move at reset (everything but the ground);
- ``surface``: the one of :data:`ipe_gym.physics.surfaces.SURFACES` its :meth:`Obstacle.face`
  presents to a vehicle (data-collection trajectories and calibration fly against it), or None;
- :meth:`Obstacle.build`, the MuJoCo geoms; :meth:`Obstacle.outline`, its top and side views;
  :meth:`Obstacle.face`, its flat face, if it has one.

The scene builder, the benchmark's drawing, the trajectories and the calibration read these from
the registry (:data:`ipe_gym.components.REGISTRY`, kind ``"obstacle"``); none keeps its own list.
This module imports nothing of ipe_gym above :mod:`ipe_gym.components` and
:mod:`ipe_gym.physics.surfaces`, so the scene builder and every consumer may import it.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Annotated, Any, ClassVar, Generic

import numpy as np
from numpy.typing import ArrayLike
from pydantic import Field

from ipe_gym.components import REGISTRY, Component, ComponentConfig, ConfigT, NonNegative, validate_config
from ipe_gym.physics.surfaces import SURFACES

ACRYLIC = (0.62, 0.82, 0.95, 0.45)  # rgba: the paper's obstacles are acrylic sheets
NO_JITTER = (0.0, 0.0, 0.0)  # m
# half-widths (m) of the uniform offset [dx, dy, dz] a movable obstacle gets at each reset
Jitter = Annotated[tuple[NonNegative, NonNegative, NonNegative], Field(description="m, >= 0")]
# a face normal within this of an axis (components of a unit vector) counts as lying along it
AXIS_TOLERANCE = 1e-9
#: Where (m) a procedural layout parks the movable obstacles it does not use, under the floor so no
#: ray or rotor reaches them; anything moved below PARKED_BELOW is out of the scene and not drawn.
PARKED_OFFSET = (0.0, 0.0, -50.0)
PARKED_BELOW = -10.0


class MovableConfig(ComponentConfig):
    """Config base of a movable obstacle type: ``jitter`` [dx, dy, dz] (m, default 0), the
    half-widths of the uniform offset drawn at each reset from the env's seed."""

    jitter: Jitter = NO_JITTER


@dataclass(frozen=True)
class Face:
    """A flat face of an obstacle, in scene coordinates (before any reset offset).

    ``point`` (3,) m lies on the face where a vehicle calibrating against it hovers in front of it
    (a ceiling plate's centre, a wall's mid-height); ``normal`` (3,) is the unit normal pointing
    away from the obstacle, into the space the vehicle flies in."""

    point: np.ndarray
    normal: np.ndarray

    @property
    def axis(self) -> int | None:
        """The coordinate axis (0, 1, 2) the normal lies along, None for a slanted face."""
        axis = int(np.argmax(np.abs(self.normal)))
        off_axis = np.delete(self.normal, axis)
        return axis if np.all(np.abs(off_axis) <= AXIS_TOLERANCE) else None


class Obstacle(Component, Generic[ConfigT]):
    """Base of every obstacle type (module docstring). All methods are classmethods of the type;
    ``config`` is always an instance of the type's ``Config``, which a typed subclass names as the
    parameter: ``class Pillar(Obstacle["Pillar.Config"])`` (a plain ``Obstacle`` base works too)."""

    kind: ClassVar[str] = "obstacle"
    movable: ClassVar[bool] = True
    surface: ClassVar[str | None] = None

    @classmethod
    def build(cls, parent: Any, config: ConfigT, name: str) -> None:
        """Add the obstacle's geoms to ``parent`` (an ``mujoco.MjsBody``: the world body for a fixed
        type, else a mocap body at the origin, so geoms take scene coordinates either way).

        Name the first geom ``name`` (``obstacle{i}_{type}``) and any further ones
        ``f"{name}_{part}"``: collision checks tell obstacles apart by these names."""
        raise NotImplementedError(f"obstacle type '{cls.name}' must define build()")

    @classmethod
    def outline(cls, config: ConfigT, offset: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """(top view (k, 2) x-y, side view (m, 2) x-z) polygons in metres of the obstacle moved by
        ``offset`` (3,) m; None for a type that is not drawn (the ground is the plots' floor)."""
        return None

    @classmethod
    def face(cls, config: ConfigT) -> Face | None:
        """The flat face that presents :attr:`surface` to a vehicle, None if there is none."""
        return None

    @classmethod
    def moved(cls, config: ConfigT, offset: np.ndarray, yaw: float) -> tuple[ConfigT, np.ndarray]:
        """(config, offset): the same obstacle described after its mocap body turned by ``yaw`` (rad)
        about the world z axis and moved by ``offset`` (3,) m, as :meth:`outline` draws it.

        Only a turn needs the type's help: a type that can be turned (it has a ``yaw`` key)
        overrides this; the others raise ValueError for a nonzero ``yaw``."""
        if yaw != 0.0:
            raise ValueError(f"obstacle type '{cls.name}' cannot be turned (it has no yaw), got a turn of {yaw:g} rad")
        return config, np.asarray(offset, dtype=float)

    @classmethod
    def validate_component(cls) -> None:
        """Checks :func:`ipe_gym.components.register` runs on a new type."""
        if cls.surface is not None and cls.surface not in SURFACES:
            raise ValueError(
                f"obstacle '{cls.name}': surface must be None or one of {', '.join(SURFACES)}, got {cls.surface!r}"
            )
        if cls.movable and "jitter" not in cls.Config.model_fields:
            raise ValueError(
                f"obstacle '{cls.name}' is movable, so its Config needs 'jitter' "
                "(derive it from ipe_gym.obstacles.MovableConfig)"
            )
        if not cls.movable and "jitter" in cls.Config.model_fields:
            raise ValueError(f"obstacle '{cls.name}' is not movable, so its Config must not have 'jitter'")
        if next(k for k in cls.__mro__ if "build" in vars(k)) is Obstacle:
            raise ValueError(f"obstacle '{cls.name}' must define build()")


def obstacle_types() -> tuple[str, ...]:
    """The registered obstacle types, in registration order."""
    return REGISTRY.names("obstacle")


def parse_obstacle(entry: Any, index: int) -> tuple[type[Obstacle], ComponentConfig]:
    """The type and validated config of ``scene.obstacles[index]``; ValueError naming the key."""
    key = f"scene.obstacles[{index}]"
    choices = ", ".join(sorted(obstacle_types()))
    if not isinstance(entry, Mapping) or "type" not in entry:
        raise ValueError(f"config key '{key}' must be a mapping with a 'type' (one of {choices})")
    kind = entry["type"]
    if not isinstance(kind, str):
        raise ValueError(f"config key '{key}.type' must be one of {choices}, got {kind!r}")
    cls = REGISTRY.get("obstacle", kind, f"{key}.type")
    config = validate_config(cls.Config, {k: v for k, v in entry.items() if k != "type"}, key)
    return cls, config


def parse_obstacles(obstacles: Any) -> list[tuple[type[Obstacle], ComponentConfig]]:
    """Type and validated config of every entry of ``scene.obstacles`` (a list), in order."""
    if not isinstance(obstacles, list):
        raise ValueError("config key 'scene.obstacles' must be a list")
    return [parse_obstacle(entry, i) for i, entry in enumerate(obstacles)]


def outlines(
    obstacles: Any, offsets: np.ndarray | None = None, yaws: np.ndarray | None = None
) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(type, top view (k, 2), side view (m, 2)) of every drawn obstacle of ``scene.obstacles``.

    ``offsets`` (n_movable, 3) m and ``yaws`` (n_movable,) rad place the movable obstacles, in their
    scene order, as ``data.mocap_pos`` and ``data.mocap_quat`` do (a turn about the world z axis,
    then the offset); missing rows mean no move. Parked obstacles (below ``PARKED_BELOW``) are left out."""
    offsets = np.zeros((0, 3)) if offsets is None else np.asarray(offsets, dtype=float).reshape(-1, 3)
    yaws = np.zeros(0) if yaws is None else np.asarray(yaws, dtype=float).reshape(-1)
    shapes, m = [], 0
    for cls, config in parse_obstacles(obstacles):
        offset, yaw = np.zeros(3), 0.0
        if cls.movable:
            offset = offsets[m] if m < len(offsets) else offset
            yaw = float(yaws[m]) if m < len(yaws) else yaw
            m += 1
            if offset[2] < PARKED_BELOW:
                continue
            config, offset = cls.moved(config, offset, yaw)
        drawn = cls.outline(config, offset)
        if drawn is not None:
            shapes.append((cls.name, *drawn))
    return shapes


def yaw_of_quat(quat: np.ndarray) -> np.ndarray:
    """Yaw (rad) of quaternions (..., 4) (w, x, y, z) that turn about z only (mocap bodies here)."""
    quat = np.asarray(quat, dtype=float)
    return 2.0 * np.arctan2(quat[..., 3], quat[..., 0])


def quat_yaw(yaw: float) -> list[float]:
    """Quaternion (w, x, y, z) of a turn by ``yaw`` (rad) about z."""
    return [float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2))]


def rotate(xy: np.ndarray, yaw: float) -> np.ndarray:
    """Points ``xy`` (2,) or (k, 2) turned by ``yaw`` (rad) about the origin."""
    xy = np.asarray(xy, dtype=float)
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * xy[..., 0] - s * xy[..., 1], s * xy[..., 0] + c * xy[..., 1]], axis=-1)


def rectangle(half_x: float, half_y: float) -> np.ndarray:
    """(4, 2) corners of a rectangle centred on the origin, counter-clockwise from (-x, -y)."""
    return np.array([[-half_x, -half_y], [half_x, -half_y], [half_x, half_y], [-half_x, half_y]])


def convex_hull(points: ArrayLike) -> np.ndarray:
    """(k, 2) convex hull of 2-D points, counter-clockwise from the lowest-x (then lowest-y)
    point, without repeated or collinear vertices (Andrew's monotone chain)."""
    pts = sorted({(float(x), float(y)) for x, y in np.asarray(points, dtype=float)})
    if len(pts) <= 2:
        return np.array(pts)

    def half(chain: Iterable[tuple[float, float]]) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for p in chain:
            while (
                len(out) >= 2
                and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1]) - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0]))
                <= 0
            ):
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])
