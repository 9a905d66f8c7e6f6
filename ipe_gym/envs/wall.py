"""IPEWall: the quadrotor near a wall whose face is the plane x = 0.5 m (cf134). Scene: ``assets/scenes/wall.yaml``."""

from ipe_gym.envs.base import IPEEnv


class IPEWallEnv(IPEEnv):
    """Near a wall whose face is the plane x = 0.5 m (cf134).

    Constructor arguments as :class:`ipe_gym.envs.base.IPEEnv`.
    """

    default_scene = "wall"
