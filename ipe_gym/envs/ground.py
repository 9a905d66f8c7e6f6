"""IPEGround: the quadrotor near a floor (cf134). Scene: ``assets/scenes/ground.yaml``."""

from ipe_gym.envs.base import IPEEnv


class IPEGroundEnv(IPEEnv):
    """Near a floor (cf134); constructor arguments as :class:`ipe_gym.envs.base.IPEEnv`."""

    default_scene = "ground"
