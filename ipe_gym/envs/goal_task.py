"""The goal-reaching task of the avoidance envs (paper section VII, Fig. 8), for n vehicles at once.

A scene with a ``task`` mapping (``assets/scenes/*_avoid.yaml``, ``course.yaml``, ``maze.yaml``)
turns its env into a task: the vehicle flies from the start through ``scene.goals`` in order. The
active goal switches to the next when the planar error falls below ``switch_radius`` (the paper's
0.03 m, Fig. 8(d)); the episode succeeds when the vehicle is within ``goal_radius`` (3-D) of the last
goal, and ends on a collision. Reward per step, every term in ``info`` under ``reward_<term>``:

- ``progress``: ``weights.progress`` times the decrease of the 3-D distance to the active goal (m);
  when the goal switches, the distance to the new goal becomes the reference, so switching itself
  pays nothing.
- ``collision``: ``weights.collision`` on the step of a vehicle-scene contact.
- ``success``: ``weights.success`` on the step the last goal is reached.
- ``time``: ``weights.time`` every step (a small negative number rewards getting there sooner).
- ``out_of_arena``: ``weights.out_of_arena`` on the step the vehicle leaves the arena, which ends
  the episode.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ipe_gym.components import ComponentConfig, Finite, Positive, validate_config


class RewardWeights(ComponentConfig):
    """``scene.task.weights``: each reward term's weight (0 when not given)."""

    progress: Finite = 0.0  # per metre of progress toward the active goal
    collision: Finite = 0.0  # per step with a contact
    success: Finite = 0.0  # once, on reaching the last goal
    time: Finite = 0.0  # per step
    # once, on the step the centre of mass leaves the arena (which ends the episode): without it,
    # flying out is a free way to stop paying the time term
    out_of_arena: Finite = 0.0


REWARD_TERMS = tuple(RewardWeights.model_fields)  # ("progress", "collision", "success", "time", "out_of_arena")


class TaskConfig(ComponentConfig):
    """``scene.task``."""

    switch_radius: Positive = 0.03  # m, planar distance at which an intermediate goal is passed
    goal_radius: Positive = 0.05  # m, distance to the last goal that counts as success
    weights: RewardWeights = RewardWeights()


@dataclass(frozen=True)
class GoalTaskSpec:
    goals: np.ndarray  # (g, 3) m, world
    switch_radius: float  # m, planar
    goal_radius: float  # m, 3-D
    weights: dict[str, float]

    @classmethod
    def from_config(cls, scene: Mapping[str, Any]) -> GoalTaskSpec | None:
        """The task of a scene config, or None for a sensing scene (no ``task`` key)."""
        task = scene.get("task")
        if task is None:
            return None
        c = validate_config(TaskConfig, task, "scene.task")
        goals = np.asarray(scene.get("goals", []), dtype=float)
        if goals.ndim != 2 or goals.shape[0] == 0 or goals.shape[1] != 3:
            raise ValueError("a scene with a task needs 'scene.goals': a list of [x, y, z] (m)")
        weights = {key: float(getattr(c.weights, key)) for key in REWARD_TERMS}
        return cls(goals, c.switch_radius, c.goal_radius, weights)


class GoalTask:
    """Goal switching, success and reward for ``n`` vehicles (arrays of shape (n, ...)).

    Every vehicle has its own goals (``goals`` (n, g, 3) m): the scene's, unless a reset gives
    others (a procedural layout draws them per episode)."""

    def __init__(self, spec: GoalTaskSpec, n: int):
        self.spec = spec
        self.goals = np.repeat(spec.goals[None], n, axis=0)
        self.goal_index = np.zeros(n, dtype=np.int64)
        self.reference = np.zeros(n)  # m, distance to the active goal at the last step
        self.succeeded = np.zeros(n, dtype=bool)

    def active_goal(self) -> np.ndarray:
        """(n, 3) m, the goal each vehicle is flying to."""
        return self.goals[np.arange(len(self.goal_index)), self.goal_index]

    def reset(self, i: int, position: np.ndarray, goals: np.ndarray | None = None) -> None:
        """Restart vehicle i at ``position``; ``goals`` (g, 3) m replace its goals (default: the scene's)."""
        if goals is not None:
            goals = np.asarray(goals, dtype=float)
            if goals.shape != self.spec.goals.shape:
                raise ValueError(f"goals must have shape {self.spec.goals.shape} (the scene's), got {goals.shape}")
        self.goals[i] = self.spec.goals if goals is None else goals
        self.goal_index[i] = 0
        self.succeeded[i] = False
        self._advance(i, position)
        self.reference[i] = np.linalg.norm(self.goals[i, self.goal_index[i]] - position)

    def _advance(self, i: int, position: np.ndarray) -> bool:
        """Switch vehicle i past every intermediate goal it is within ``switch_radius`` of (planar)."""
        goals, last, switched = self.goals[i], self.goals.shape[1] - 1, False
        while (
            self.goal_index[i] < last
            and np.hypot(*(goals[self.goal_index[i], :2] - position[:2])) < self.spec.switch_radius
        ):
            self.goal_index[i] += 1
            switched = True
        return switched

    def step(
        self,
        position: np.ndarray,
        collision: np.ndarray,
        active: np.ndarray | None = None,
        out_of_arena: np.ndarray | None = None,
    ) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]:
        """True positions (n, 3) m, collisions (n,) and departures from the arena (n,) after a step ->
        reward (n,), the reward terms {name: (n,)} and success (n,). ``active`` (n,) bool limits the
        update to some vehicles."""
        n = len(self.goal_index)
        active = np.ones(n, dtype=bool) if active is None else active
        w = self.spec.weights
        terms = {name: np.zeros(n) for name in REWARD_TERMS}
        success = np.zeros(n, dtype=bool)
        for i in np.flatnonzero(active):
            distance = float(np.linalg.norm(self.goals[i, self.goal_index[i]] - position[i]))
            terms["progress"][i] = w["progress"] * (self.reference[i] - distance)
            if self._advance(int(i), position[i]):
                distance = float(np.linalg.norm(self.goals[i, self.goal_index[i]] - position[i]))
            self.reference[i] = distance
            last = self.goal_index[i] == self.goals.shape[1] - 1
            success[i] = bool(last and distance < self.spec.goal_radius and not self.succeeded[i])
            self.succeeded[i] |= success[i]
            terms["collision"][i] = w["collision"] * float(collision[i])
            terms["success"][i] = w["success"] * float(success[i])
            terms["time"][i] = w["time"]
            terms["out_of_arena"][i] = w["out_of_arena"] * float(out_of_arena is not None and out_of_arena[i])
        reward = sum((terms[name] for name in REWARD_TERMS), np.zeros(n))
        return reward, terms, success
