"""IPEMaze: the quadrotor near the three-wall maze of Fig. 1(a) (cf134), a zigzag through four goals.

Scene: ``assets/scenes/maze.yaml``.
"""

from ipe_gym.envs.base import IPEEnv


class IPEMazeEnv(IPEEnv):
    """Near the three-wall maze of Fig. 1(a) (cf134); constructor arguments as :class:`ipe_gym.envs.base.IPEEnv`."""

    default_scene = "maze"
