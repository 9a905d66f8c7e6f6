"""The built-in obstacle types of ``scene.obstacles`` (all lengths in metres, angles in radians):

- ``ground``: floor plane at ``height``; fixed (not a mocap body).
- ``ceiling`` / ``ceiling_feature``: horizontal plate, lower face at ``height``, centred at
  ``center`` [x, y], half-extents ``size`` [x, y], ``thickness``.
- ``wall``: vertical plate standing on z = 0, centred at ``center`` [x, y], half-extents ``size``
  [thickness/2, length/2], ``height``, turned by ``yaw`` about z.
- ``block``: a box standing on z = 0 (a raised floor), the same keys as a wall.
- ``ramp``: a slope that rises ``rise`` over ``length`` along its own +x from ``start`` [x, y],
  ``width`` wide, then a level platform ``platform_length`` long at the top; turned by ``yaw``.

Every type but the ground also takes ``jitter`` (:class:`ipe_gym.obstacles.base.MovableConfig`).
"""

from __future__ import annotations

from typing import Any, ClassVar

import mujoco
import numpy as np

from ipe_gym.components import ComponentConfig, Finite, NonNegative, Positive, Vec2
from ipe_gym.obstacles.base import ACRYLIC, Face, MovableConfig, Obstacle, convex_hull, quat_yaw, rectangle, rotate

PositiveVec2 = tuple[Positive, Positive]
PLATE_THICKNESS = 0.006  # m, the paper's acrylic sheets
RAMP_HALF_THICKNESS = 0.005  # m, half the thickness of the thin box that makes a ramp's slope
GROUND_PLANE_SIZE = [0, 0, 0.05]  # MuJoCo plane size: infinite extent, 0.05 m grid spacing when drawn


class Ground(Obstacle["Ground.Config"]):
    """An infinite floor plane at ``height``."""

    name: ClassVar[str] = "ground"
    movable: ClassVar[bool] = False
    surface: ClassVar[str | None] = "ground"

    class Config(ComponentConfig):
        height: Finite = 0.0  # m

    @classmethod
    def build(cls, parent: Any, config: Config, name: str) -> None:
        parent.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=GROUND_PLANE_SIZE,
            pos=[0, 0, float(config.height)],
            material="floor",
        )

    @classmethod
    def face(cls, config: Config) -> Face:
        return Face(np.array([0.0, 0.0, float(config.height)]), np.array([0.0, 0.0, 1.0]))


class Ceiling(Obstacle["Ceiling.Config"]):
    """A horizontal plate whose lower face is at ``height``."""

    name: ClassVar[str] = "ceiling"
    surface: ClassVar[str | None] = "ceiling"

    class Config(MovableConfig):
        center: Vec2  # m
        height: Finite  # m, of the lower face
        size: PositiveVec2  # m, half-extents along x and y
        thickness: Positive = PLATE_THICKNESS  # m

    @classmethod
    def build(cls, parent: Any, config: Config, name: str) -> None:
        half_t = float(config.thickness) / 2
        parent.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[*config.size, half_t],
            pos=[*config.center, float(config.height) + half_t],
            rgba=ACRYLIC,
        )

    @classmethod
    def outline(cls, config: Config, offset: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        (cx, cy), (hx, hy), dx, dz = config.center, config.size, offset[0], offset[2]
        top = rectangle(hx, hy) + (cx, cy) + offset[:2]
        z, t = config.height, config.thickness
        side = np.array(
            [[cx - hx + dx, z + dz], [cx + hx + dx, z + dz], [cx + hx + dx, z + t + dz], [cx - hx + dx, z + t + dz]]
        )
        return top, side

    @classmethod
    def face(cls, config: Config) -> Face:
        return Face(np.array([*config.center, float(config.height)]), np.array([0.0, 0.0, -1.0]))


class CeilingFeature(Ceiling):
    """A small ceiling plate (a light, a beam): a ceiling under another name, so scenes and plots
    can tell the room's ceiling from features hanging in it."""

    name: ClassVar[str] = "ceiling_feature"


class Wall(Obstacle["Wall.Config"]):
    """A vertical plate standing on z = 0, turned by ``yaw`` about z."""

    name: ClassVar[str] = "wall"
    surface: ClassVar[str | None] = "wall"

    class Config(MovableConfig):
        center: Vec2  # m
        size: PositiveVec2  # m, half-extents [thickness/2, length/2] before the turn
        height: Positive  # m
        yaw: Finite = 0.0  # rad

    @classmethod
    def build(cls, parent: Any, config: Config, name: str) -> None:
        half_h = float(config.height) / 2
        parent.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[*config.size, half_h],
            pos=[*config.center, half_h],
            quat=quat_yaw(float(config.yaw)),
            rgba=ACRYLIC,
        )

    @classmethod
    def outline(cls, config: Config, offset: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        top = rotate(rectangle(*config.size), config.yaw) + config.center + offset[:2]
        xs, dz, h = top[:, 0], offset[2], config.height
        side = np.array([[xs.min(), dz], [xs.max(), dz], [xs.max(), h + dz], [xs.min(), h + dz]])
        return top, side

    @classmethod
    def moved(cls, config: Config, offset: np.ndarray, yaw: float) -> tuple[Config, np.ndarray]:
        centre = rotate(np.asarray(config.center, dtype=float), yaw) + offset[:2]
        turned = config.model_copy(update={"center": tuple(centre), "yaw": float(config.yaw) + yaw})
        return turned, np.array([0.0, 0.0, offset[2]])

    @classmethod
    def face(cls, config: Config) -> Face:
        """The face on the wall's own -x side (the face a yaw-0 wall turns to the origin)."""
        yaw = float(config.yaw)
        centre = np.asarray(config.center, dtype=float) + rotate(np.array([-float(config.size[0]), 0.0]), yaw)
        # mid-height, so the side rays of every rotor see the face
        return Face(np.array([*centre, float(config.height) / 2]), np.array([-np.cos(yaw), -np.sin(yaw), 0.0]))


class Block(Wall):
    """A box standing on z = 0 (a raised floor); keys as a wall. Its top presents a ground."""

    name: ClassVar[str] = "block"
    surface: ClassVar[str | None] = "ground"

    @classmethod
    def face(cls, config: Wall.Config) -> Face:
        return Face(np.array([*config.center, float(config.height)]), np.array([0.0, 0.0, 1.0]))


class Ramp(Obstacle["Ramp.Config"]):
    """A slope rising ``rise`` over ``length`` along its own +x from ``start``, then a level
    platform; turned by ``yaw`` about z at ``start``."""

    name: ClassVar[str] = "ramp"
    surface: ClassVar[str | None] = "ground"

    class Config(MovableConfig):
        start: Vec2  # m, foot of the slope on its centre line
        length: Positive  # m, horizontal run of the slope
        width: Positive  # m
        rise: Positive  # m
        platform_length: NonNegative = 0.0  # m; 0 means no platform
        yaw: Finite = 0.0  # rad

    @classmethod
    def build(cls, parent: Any, config: Config, name: str) -> None:
        yaw, length, rise, width = float(config.yaw), float(config.length), float(config.rise), float(config.width)
        slope = float(np.arctan2(rise, length))
        half_len, half_t = float(np.hypot(length, rise)) / 2, RAMP_HALF_THICKNESS
        # slope: a thin box whose top face runs from (start, 0) to (start + length, rise)
        mid = np.array(config.start) + rotate(np.array([length / 2, 0.0]), yaw)
        drop = half_t / np.cos(slope)
        pitch_quat = np.array([np.cos(-slope / 2), 0.0, np.sin(-slope / 2), 0.0])
        quat = np.empty(4)
        mujoco.mju_mulQuat(quat, np.array(quat_yaw(yaw)), pitch_quat)
        parent.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[half_len, width / 2, half_t],
            pos=[*mid, rise / 2 - drop],
            quat=quat.tolist(),
            rgba=ACRYLIC,
        )
        platform = float(config.platform_length)
        if platform > 0:
            centre = np.array(config.start) + rotate(np.array([length + platform / 2, 0.0]), yaw)
            parent.add_geom(
                name=f"{name}_platform",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[platform / 2, width / 2, rise / 2],
                pos=[*centre, rise / 2],
                quat=quat_yaw(yaw),
                rgba=ACRYLIC,
            )

    @classmethod
    def moved(cls, config: Config, offset: np.ndarray, yaw: float) -> tuple[Config, np.ndarray]:
        start = rotate(np.asarray(config.start, dtype=float), yaw) + offset[:2]
        turned = config.model_copy(update={"start": tuple(start), "yaw": float(config.yaw) + yaw})
        return turned, np.array([0.0, 0.0, offset[2]])

    @classmethod
    def _corners(cls, config: Config) -> tuple[np.ndarray, np.ndarray]:
        """(8, 2) x-y and (8,) z of the solid's corners in its own frame (x along the slope)."""
        end, half_w, rise = config.length + config.platform_length, config.width / 2, config.rise
        u = np.array([0.0, 0.0, config.length, config.length, end, end, end, end])
        v = np.array([-half_w, half_w, -half_w, half_w, -half_w, half_w, -half_w, half_w])
        z = np.array([0.0, 0.0, rise, rise, rise, rise, 0.0, 0.0])
        return np.stack([u, v], axis=1), z

    @classmethod
    def outline(cls, config: Config, offset: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        end, half_w = config.length + config.platform_length, config.width / 2
        footprint = np.array([[0.0, -half_w], [end, -half_w], [end, half_w], [0.0, half_w]])
        top = rotate(footprint, config.yaw) + config.start + offset[:2]
        # the solid (slope under a platform) is convex, so its side view is the hull of its corners
        uv, z = cls._corners(config)
        x = rotate(uv, config.yaw)[:, 0] + config.start[0] + offset[0]
        side = convex_hull(np.stack([x, z + offset[2]], axis=1))
        return top, side

    @classmethod
    def face(cls, config: Config) -> Face:
        """The slope's top face, at its middle (slanted: no axis-aligned flight can use it)."""
        yaw, slope = float(config.yaw), float(np.arctan2(config.rise, config.length))
        mid = np.asarray(config.start, dtype=float) + rotate(np.array([config.length / 2, 0.0]), yaw)
        normal = np.array([-np.sin(slope) * np.cos(yaw), -np.sin(slope) * np.sin(yaw), np.cos(slope)])
        return Face(np.array([*mid, config.rise / 2]), normal)


BUILTIN = (Ground, Ceiling, CeilingFeature, Wall, Block, Ramp)
