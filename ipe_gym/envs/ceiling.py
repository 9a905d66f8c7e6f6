"""IPECeiling: the quadrotor near a ceiling plate 1.5 m above the floor (cf134).

Scene: ``assets/scenes/ceiling.yaml``.
"""

from ipe_gym.envs.base import IPEEnv


class IPECeilingEnv(IPEEnv):
    """Near a ceiling plate 1.5 m above the floor (cf134).

    Constructor arguments as :class:`ipe_gym.envs.base.IPEEnv`.
    """

    default_scene = "ceiling"
