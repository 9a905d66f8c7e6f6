"""Obstacle types of ``scene.obstacles``: one component class each (:class:`~ipe_gym.obstacles.base.Obstacle`).

Importing this package registers the built-ins (:mod:`ipe_gym.obstacles.builtin`: ground,
ceiling, ceiling_feature, wall, block, ramp). A user's type is one class and one call::

    from ipe_gym.components import Positive, Vec2, register
    from ipe_gym.obstacles import MovableConfig, Obstacle

    class Pillar(Obstacle):
        name, surface = "pillar", "wall"
        class Config(MovableConfig):
            center: Vec2
            radius: Positive
            height: Positive
        @classmethod
        def build(cls, parent, config, name): ...   # add the MuJoCo geoms
        @classmethod
        def outline(cls, config, offset): ...       # top and side views for the plots

    register(Pillar)   # then {type: pillar, center: [0.6, 0], radius: 0.2, height: 2} in a scene

(see ``examples/extend_obstacle.py``).
"""

from ipe_gym.components import register
from ipe_gym.obstacles.base import (
    ACRYLIC,
    AXIS_TOLERANCE,
    PARKED_BELOW,
    PARKED_OFFSET,
    Face,
    Jitter,
    MovableConfig,
    Obstacle,
    convex_hull,
    obstacle_types,
    outlines,
    parse_obstacle,
    parse_obstacles,
    quat_yaw,
    rectangle,
    rotate,
    yaw_of_quat,
)
from ipe_gym.obstacles.builtin import BUILTIN, Block, Ceiling, CeilingFeature, Ground, Ramp, Wall

for _obstacle in BUILTIN:
    register(_obstacle)

__all__ = [
    "ACRYLIC",
    "AXIS_TOLERANCE",
    "BUILTIN",
    "Block",
    "Ceiling",
    "CeilingFeature",
    "Face",
    "Ground",
    "Jitter",
    "MovableConfig",
    "Obstacle",
    "PARKED_BELOW",
    "PARKED_OFFSET",
    "Ramp",
    "Wall",
    "convex_hull",
    "obstacle_types",
    "outlines",
    "parse_obstacle",
    "parse_obstacles",
    "quat_yaw",
    "rectangle",
    "rotate",
    "yaw_of_quat",
]
