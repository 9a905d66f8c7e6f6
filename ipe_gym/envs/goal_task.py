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
from ipe_gym.kernels import kernel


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


# each term's row in the (terms + 2, n) array the compiled step fills, then the reward's and the
# goal distance's
PROGRESS, COLLISION, SUCCESS, TIME, OUT_OF_ARENA = (
    REWARD_TERMS.index(name) for name in ("progress", "collision", "success", "time", "out_of_arena")
)
REWARD_ROW, DISTANCE_ROW = len(REWARD_TERMS), len(REWARD_TERMS) + 1
_TERM_KEYS = tuple(f"reward_{name}" for name in REWARD_TERMS)


@kernel
def _advance(goals: np.ndarray, goal_index: np.ndarray, i: int, position: np.ndarray, switch_radius: float) -> bool:
    """Switch vehicle i past every intermediate goal it is within ``switch_radius`` of (planar);
    whether it switched."""
    last, switched = goals.shape[1] - 1, False
    while goal_index[i] < last:
        goal = goals[i, goal_index[i]]
        if np.hypot(goal[0] - position[0], goal[1] - position[1]) >= switch_radius:
            break
        goal_index[i] += 1
        switched = True
    return switched


@kernel
def _goal_distance(goals: np.ndarray, goal_index: np.ndarray, i: int, position: np.ndarray) -> float:
    """m, 3-D distance of vehicle i to its active goal."""
    goal = goals[i, goal_index[i]]
    dx, dy, dz = goal[0] - position[0], goal[1] - position[1], goal[2] - position[2]
    return np.sqrt(dx * dx + dy * dy + dz * dz)


@kernel
def _active_goals(goals: np.ndarray, goal_index: np.ndarray, out: np.ndarray) -> None:
    for i in range(goals.shape[0]):
        for k in range(3):
            out[i, k] = goals[i, goal_index[i], k]


@kernel
def _goal_distances(goals: np.ndarray, goal_index: np.ndarray, position: np.ndarray, out: np.ndarray) -> None:
    for i in range(goals.shape[0]):
        out[i] = _goal_distance(goals, goal_index, i, position[i])


@kernel
def _step_task(
    goals: np.ndarray,
    goal_index: np.ndarray,
    reference: np.ndarray,
    succeeded: np.ndarray,
    position: np.ndarray,
    collision: np.ndarray,
    active: np.ndarray,
    out_of_arena: np.ndarray,
    switch_radius: float,
    goal_radius: float,
    weights: np.ndarray,
    values: np.ndarray,
    goal: np.ndarray,
    success: np.ndarray,
) -> None:
    """One step of every vehicle's task, in place (see GoalTask.step): ``values`` rows are the reward
    terms, the reward and the distance to the active goal, ``goal`` (n, 3) the active goal; the
    vehicles not ``active`` get zero terms."""
    last = goals.shape[1] - 1
    for i in range(goals.shape[0]):
        for row in range(REWARD_ROW + 1):
            values[row, i] = 0.0
        success[i] = False
        if active[i]:
            distance = _goal_distance(goals, goal_index, i, position[i])
            values[PROGRESS, i] = weights[PROGRESS] * (reference[i] - distance)
            if _advance(goals, goal_index, i, position[i], switch_radius):
                distance = _goal_distance(goals, goal_index, i, position[i])
            reference[i] = distance
            success[i] = goal_index[i] == last and distance < goal_radius and not succeeded[i]
            succeeded[i] = succeeded[i] or success[i]
            values[COLLISION, i] = weights[COLLISION] * (1.0 if collision[i] else 0.0)
            values[SUCCESS, i] = weights[SUCCESS] * (1.0 if success[i] else 0.0)
            values[TIME, i] = weights[TIME]
            values[OUT_OF_ARENA, i] = weights[OUT_OF_ARENA] * (1.0 if out_of_arena[i] else 0.0)
            total = 0.0
            for term in range(REWARD_ROW):
                total += values[term, i]
            values[REWARD_ROW, i] = total
        values[DISTANCE_ROW, i] = _goal_distance(goals, goal_index, i, position[i])
        for k in range(3):
            goal[i, k] = goals[i, goal_index[i], k]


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
        self._weights = np.array([spec.weights[name] for name in REWARD_TERMS])
        self._all = np.ones(n, dtype=bool)
        self._nowhere = np.zeros(n, dtype=bool)
        # step_vehicle's scratch: it returns their entries as Python numbers
        self._values, self._success = np.empty((REWARD_ROW + 2, n)), np.empty(n, dtype=bool)

    def active_goal(self) -> np.ndarray:
        """(n, 3) m, the goal each vehicle is flying to (a new array)."""
        out = np.empty((len(self.goal_index), 3))
        _active_goals(self.goals, self.goal_index, out)
        return out

    def goal_distance(self, position: np.ndarray) -> np.ndarray:
        """(n,) m, each vehicle's 3-D distance from ``position`` (n, 3) m to its active goal."""
        out = np.empty(len(self.goal_index))
        _goal_distances(self.goals, self.goal_index, np.asarray(position, dtype=float), out)
        return out

    def reset(self, i: int, position: np.ndarray, goals: np.ndarray | None = None) -> None:
        """Restart vehicle i at ``position``; ``goals`` (g, 3) m replace its goals (default: the scene's)."""
        if goals is not None:
            goals = np.asarray(goals, dtype=float)
            if goals.shape != self.spec.goals.shape:
                raise ValueError(f"goals must have shape {self.spec.goals.shape} (the scene's), got {goals.shape}")
        self.goals[i] = self.spec.goals if goals is None else goals
        self.goal_index[i] = 0
        self.succeeded[i] = False
        position = np.asarray(position, dtype=float)
        _advance(self.goals, self.goal_index, i, position, self.spec.switch_radius)
        self.reference[i] = _goal_distance(self.goals, self.goal_index, i, position)

    def step(
        self,
        position: np.ndarray,
        collision: np.ndarray,
        active: np.ndarray | None = None,
        out_of_arena: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """True positions (n, 3) m, collisions (n,) and departures from the arena (n,) after a step ->
        reward (n,), success (n,) and the task's info arrays (:meth:`infos`), new arrays, from one
        compiled call. ``active`` (n,) bool limits the update to some vehicles."""
        n = len(self.goal_index)
        values, goal, success = np.empty((REWARD_ROW + 2, n)), np.empty((n, 3)), np.empty(n, dtype=bool)
        self._run(
            np.asarray(position, dtype=float),
            np.asarray(collision, dtype=bool),
            self._all if active is None else np.asarray(active, dtype=bool),
            self._nowhere if out_of_arena is None else np.asarray(out_of_arena, dtype=bool),
            values,
            goal,
            success,
        )
        return values[REWARD_ROW], success, self._report(values, goal, success.copy())

    def step_vehicle(
        self, position: np.ndarray, collision: np.ndarray, out_of_arena: np.ndarray
    ) -> tuple[float, bool, dict[str, Any]]:
        """:meth:`step` of a task of one vehicle (n = 1), as a single env reports it: the reward, the
        success and the info entries, numbers as Python scalars. ``position`` (1, 3) float64 m;
        ``collision`` and ``out_of_arena`` (1,) numbers, nonzero for yes (the simulator's contact
        count and readout column, passed as they are: two comparisons cost more than the update)."""
        values, success, goal = self._values, self._success, np.empty((1, 3))  # goal[0] is returned
        self._run(position, collision, self._all, out_of_arena, values, goal, success)
        return float(values[REWARD_ROW, 0]), bool(success[0]), self._vehicle_report(values, goal, success)

    def _run(
        self,
        position: np.ndarray,
        collision: np.ndarray,
        active: np.ndarray,
        out_of_arena: np.ndarray,
        values: np.ndarray,
        goal: np.ndarray,
        success: np.ndarray,
    ) -> None:
        _step_task(
            self.goals,
            self.goal_index,
            self.reference,
            self.succeeded,
            position,
            collision,
            active,
            out_of_arena,
            self.spec.switch_radius,
            self.spec.goal_radius,
            self._weights,
            values,
            goal,
            success,
        )

    def infos(self, position: np.ndarray) -> dict[str, np.ndarray]:
        """The task's info arrays (n, ...) for vehicles at ``position`` (n, 3) m, as a reset leaves
        them: ``reward_<term>`` (zero), ``is_success`` (False), ``goal_index``, ``goal`` (m) and
        ``goal_distance`` (m); new arrays. :meth:`step` returns the same keys."""
        n = len(self.goal_index)
        values = np.zeros((REWARD_ROW + 2, n))
        values[DISTANCE_ROW] = self.goal_distance(position)
        return self._report(values, self.active_goal(), np.zeros(n, dtype=bool))

    def vehicle_infos(self, position: np.ndarray) -> dict[str, Any]:
        """:meth:`infos` of a task of one vehicle at ``position`` (1, 3) m, as :meth:`step_vehicle` reports them."""
        values = np.zeros((REWARD_ROW + 2, 1))
        values[DISTANCE_ROW] = self.goal_distance(position)
        return self._vehicle_report(values, self.active_goal(), np.zeros(1, dtype=bool))

    def _report(self, values: np.ndarray, goal: np.ndarray, success: np.ndarray) -> dict[str, np.ndarray]:
        infos: dict[str, np.ndarray] = dict(
            zip(_TERM_KEYS, values, strict=False)
        )  # rows of one new block; its last two are not terms
        infos.update(
            is_success=success, goal_index=self.goal_index.copy(), goal=goal, goal_distance=values[DISTANCE_ROW]
        )
        return infos

    def _vehicle_report(self, values: np.ndarray, goal: np.ndarray, success: np.ndarray) -> dict[str, Any]:
        """:meth:`_report`'s entries for the only vehicle, numbers as Python scalars (one ``tolist``
        for the column: converting ten (1,) arrays one by one cost a single env's step about 10 us)."""
        column = values[:, 0].tolist()
        infos: dict[str, Any] = dict(zip(_TERM_KEYS, column, strict=False))
        infos.update(
            is_success=bool(success[0]),
            goal_index=int(self.goal_index[0]),
            goal=goal[0],
            goal_distance=column[DISTANCE_ROW],
        )
        return infos
