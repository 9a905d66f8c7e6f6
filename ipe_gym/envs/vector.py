"""The native vector env: n vehicles of one scene stepped together by one compiled call.

``gym.make_vec(id, num_envs=n, vectorization_mode="vector_entry_point")`` builds it. Every vehicle
has its own MjData and its own seeded generator, exactly like a single env, so vehicle i of a
vector env reset with ``seed=s`` produces the same observations, rewards and infos as a single env
reset with ``seed=s + i``. Autoreset follows Gymnasium's next-step mode: the step after a vehicle's
episode ends resets it (ignoring its action) and returns its first observation, reward 0.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ipe_gym.config import ConfigSource
from ipe_gym.envs import interface
from ipe_gym.envs.channels import make_channels
from ipe_gym.envs.goal_task import GoalTask, GoalTaskSpec
from ipe_gym.envs.interface import EnvSettings, start_pose
from ipe_gym.layout_config import build_env_config
from ipe_gym.layouts import Layout, make_layout_generator
from ipe_gym.sim import FlightSimulator


class IPEVectorEnv(VectorEnv):
    """``num_envs`` vehicles in ``scene``; the other arguments are those of
    :class:`ipe_gym.envs.base.IPEEnv`, plus ``max_episode_steps`` (truncation; None for none)."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        scene: ConfigSource = "ceiling",
        config: ConfigSource = None,
        action_mode: str = "velocity",
        terminate_on_collision: bool | None = None,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        oracle: bool = False,
        layout_split: str | None = None,
        difficulty: int | None = None,
    ):
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be a whole number >= 1, got {num_envs!r}")
        if render_mode is not None:
            raise ValueError("the native vector env does not render; use vectorization_mode='sync' to render")
        self.config = build_env_config(scene, config, layout_split, difficulty)
        self.action_mode = action_mode
        self.settings = EnvSettings.from_config(self.config, action_mode, terminate_on_collision)
        self.max_episode_steps = max_episode_steps
        self.num_envs = num_envs
        self.render_mode = None
        self._sim = FlightSimulator(self.config, num_envs)
        spec = GoalTaskSpec.from_config(self.config["scene"])
        self.task = None if spec is None else GoalTask(spec, num_envs)
        self._layouts = make_layout_generator(self.config, self._sim.scene)
        self.layouts: list[Layout | None] = [None] * num_envs  # each vehicle's procedural layout
        self.oracle = bool(oracle)
        self._task_info: dict[str, Any] = {}
        self._channels = make_channels(self.config, self._sim, self.task, self.oracle)
        self._reader = interface.ObservationReader(self._channels, num_envs)
        self.single_observation_space = interface.observation_space(self._channels)
        self.single_action_space = interface.action_space(
            action_mode, self.settings.arena_low, self.settings.arena_high, self._sim.n_rotors
        )
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._rngs: list[np.random.Generator | None] = [None] * num_envs
        self._elapsed = np.zeros(num_envs, dtype=np.int64)
        self._time = np.zeros(num_envs)
        self._autoreset = np.zeros(num_envs, dtype=bool)

    @property
    def simulator(self) -> FlightSimulator:
        return self._sim

    @property
    def channels(self) -> tuple:
        """The observation channels (:mod:`ipe_gym.envs.channels`), in observation order."""
        return tuple(self._channels)

    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: Mapping[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        options = dict(options or {})
        mask = np.asarray(options.pop("reset_mask", np.ones(self.num_envs, dtype=bool)), dtype=bool)
        if mask.shape != (self.num_envs,):
            raise ValueError(f"options['reset_mask'] must have shape ({self.num_envs},), got {mask.shape}")
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed must be an int or {self.num_envs} seeds, got {len(seeds)}")
        start_pose(self.config, options, self.settings.arena_low, self.settings.arena_high)  # validate first
        for i in np.flatnonzero(mask):
            if seeds[i] is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(seeds[i])
            self._reset_one(int(i), options)
        infos = interface.infos(self._sim, self._time)
        if self.task is not None:
            fresh = self.task.infos(infos["position"])
            if self._task_info:  # vehicles outside the reset mask keep their info
                for key, value in fresh.items():
                    value[~mask] = self._task_info[key][~mask]
            self._task_info = fresh
        return self._observations(), self._infos(infos)

    def _reset_one(self, i: int, options: Mapping[str, Any]) -> None:
        """Reset vehicle i; an autoreset passes no options, as Gymnasium's vector envs do."""
        s, rng = self.settings, self._rngs[i]
        assert rng is not None  # reset() seeds a vehicle before its first reset
        plan = interface.draw_reset(self.config, self._sim, options, rng, s.arena_low, s.arena_high, self._layouts)
        self.layouts[i] = plan.layout
        self._sim.reset(i, plan.position, plan.yaw, rng, plan.obstacle_offsets, plan.obstacle_yaws)
        for channel in self._channels:
            channel.reset(i, rng)
        if self.task is not None:
            self.task.reset(i, self._sim.true_state(i)["position"], plan.goals)
        self._elapsed[i], self._time[i], self._autoreset[i] = 0, 0.0, False

    def step(
        self, actions: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        rngs = [rng for rng in self._rngs if rng is not None]
        if len(rngs) != self.num_envs:
            raise RuntimeError("call reset() before step()")
        try:
            actions = np.asarray(actions, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"actions must be {self.action_space.shape} numbers, got {actions!r}") from None
        if actions.shape != self.action_space.shape:
            raise ValueError(f"actions must have shape {self.action_space.shape}, got {actions.shape}")
        if not np.isfinite(actions).all():
            raise ValueError("actions must be finite")
        stepping = ~self._autoreset
        s = self.settings
        motors = interface.apply_actions(self._sim, self.action_mode, actions, s.max_speed, s.arena_low, s.arena_high)
        self._sim.step(rngs, motors, active=stepping)
        restarted = np.flatnonzero(self._autoreset)
        for i in restarted:
            self._reset_one(int(i), {})
        self._elapsed[stepping] += 1
        self._time[stepping] += self._sim.control_dt
        infos = interface.infos(self._sim, self._time)
        rewards, success = np.zeros(self.num_envs), np.zeros(self.num_envs, dtype=bool)
        if self.task is not None:
            rewards, success, self._task_info = interface.task_update(
                self.task, infos, stepping, previous=self._task_info, reset=np.isin(np.arange(self.num_envs), restarted)
            )
        infos = self._infos(infos)
        terminated = stepping & (infos["out_of_arena"] | (infos["collision"] & s.terminate_on_collision) | success)
        truncated = stepping & ~terminated
        truncated &= self._elapsed >= self.max_episode_steps if self.max_episode_steps is not None else False
        self._autoreset = terminated | truncated
        return self._observations(), rewards, terminated, truncated, infos

    def _observations(self) -> dict[str, np.ndarray]:
        return self._reader.read()

    def _infos(self, infos: dict[str, Any]) -> dict[str, Any]:
        """``infos`` with the task's info and Gymnasium's presence masks."""
        infos.update({key: value.copy() for key, value in self._task_info.items()})
        present = np.ones(self.num_envs, dtype=bool)
        infos.update({f"_{key}": present for key in list(infos)})
        return infos

    def close(self, **kwargs: Any) -> None:
        self.closed = True
