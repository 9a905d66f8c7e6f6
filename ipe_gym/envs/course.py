"""IPECourse: the quadrotor near the ramp, platform, wall and ceiling-feature course of Fig. 1(b)
(cf134), a two-goal task (Fig. 8(d)).

Scene: ``assets/scenes/course.yaml``.
"""

from ipe_gym.envs.base import IPEEnv


class IPECourseEnv(IPEEnv):
    """Near the ramp, platform, wall and ceiling-feature course of Fig. 1(b) (cf134).

    Constructor arguments as :class:`ipe_gym.envs.base.IPEEnv`.
    """

    default_scene = "course"
