"""Add an avoidance policy from user code: one class, one registration call.

The policy is ``brake``, a rule on the true distances (so it needs an ``oracle=True`` env): fly the
attraction to the goal, but while any surface is closer than ``distance`` stop and back straight
away from the nearest one (up from the ground, down from a ceiling, away from a wall). Its
settings are a typed config, read from the ``policies.brake`` section of the avoidance config
(``--config``). No package file changes; the benchmark flies it beside the built-ins:

    ipe-gym --plugin examples/extend_policy.py benchmark --task ground --policies none,brake --episodes 5
"""

from __future__ import annotations

import numpy as np

from ipe_gym.avoidance.policies import Policy, PolicySetup
from ipe_gym.avoidance.potential_field import Distances
from ipe_gym.components import ComponentConfig, Positive, register


class BrakePolicy(Policy):
    """The attraction, except that closer than ``distance`` to a surface it stops and backs away."""

    name = "brake"
    summary = "the attraction; nearer than policies.brake.distance to a surface, stop and back away"
    needs_oracle = True

    class Config(ComponentConfig):
        distance: Positive = 0.12  # m, rotor hub to surface
        speed: Positive = 0.1  # m/s, backing away

    def __init__(self, settings: Config, setup: PolicySetup):
        self.settings = settings
        self.field = setup.field(obstacles=())  # the attraction alone
        self.max_speed = setup.max_speed  # m/s of a full action

    @classmethod
    def build(cls, setup: PolicySetup) -> BrakePolicy:
        return cls(setup.settings(cls), setup)

    def act(self, observation):
        distance = observation["true_distance"]  # ground, ceiling, wall (m)
        nearest = int(np.argmin(distance))
        if distance[nearest] >= self.settings.distance:
            return self.field.action(observation["goal_delta"], Distances(), self.max_speed)  # senses nothing
        away = [np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, -1.0]), -np.asarray(observation["wall_direction"])]
        return np.clip(self.settings.speed * away[nearest] / self.max_speed, -1.0, 1.0).astype(np.float32)


register(BrakePolicy)
