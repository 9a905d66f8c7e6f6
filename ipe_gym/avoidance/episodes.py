"""One benchmark episode: which task, which layouts, and flying a policy through it.

:func:`run_episode` flies one episode of a policy on a goal task and returns an
:class:`EpisodeResult`; the benchmark (:mod:`ipe_gym.avoidance.benchmark`) spreads episodes over
workers, and :mod:`ipe_gym.avoidance.report` summarises and draws them.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import ipe_gym  # noqa: F401  (registers the env ids)
from ipe_gym.avoidance.policies import make_policy
from ipe_gym.envs import ENV_IDS, LAYOUT_TASKS, TASK_IDS
from ipe_gym.layout_config import SPLITS, build_env_config, layout_config
from ipe_gym.obstacles import yaw_of_quat

EPISODE_SCALARS = (
    "task",
    "policy",
    "episode",
    "seed",
    "success",
    "collision",
    "min_clearance",
    "time_to_goal",
    "path_length",
    "steps",
    "layout",
    "split",
)
EPISODE_ARRAYS = ("trajectory", "obstacle_offsets", "obstacle_yaws", "goals")


@dataclass
class EpisodeResult:
    task: str
    policy: str
    episode: int
    seed: int
    success: bool
    collision: bool
    min_clearance: float  # m
    time_to_goal: float  # s, nan unless success
    path_length: float  # m
    steps: int
    layout: int  # the procedural layout's id, -1 for a fixed scene
    # the layout's split: an id names one layout per split, so (split, layout) names a layout
    split: str = ""  # "train" or "test"; "" for a fixed scene
    path_change: float = math.nan  # m, mean distance of the path to its rerun's without obstacles
    trajectory: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 3)))  # (steps + 1, 3) m
    obstacle_offsets: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 3)))  # (n_mocap, 3) m
    obstacle_yaws: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))  # (n_mocap,) rad
    goals: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 3)))  # (g, 3) m


@dataclass(frozen=True)
class LayoutChoice:
    """Which procedural layouts a task's episodes draw: the split, and the difficulty (None: the scene's)."""

    split: str = "test"
    difficulty: int | None = None

    def label(self) -> str:
        return f"{self.split} split" + ("" if self.difficulty is None else f", difficulty {self.difficulty}")


def layout_choice(task: str, split: str | None = None, difficulty: int | None = None) -> LayoutChoice | None:
    """The layouts a task's episodes draw from: the ``test`` split by default for a procedural task,
    None for a fixed one (where giving a split or a difficulty is a ValueError)."""
    if task not in LAYOUT_TASKS:
        if split is not None or difficulty is not None:
            raise ValueError(
                f"--split and --difficulty apply to the procedural tasks ({', '.join(LAYOUT_TASKS)}); "
                f"task {task!r} has a fixed layout"
            )
        return None
    split = "test" if split is None else split
    if split not in SPLITS:
        raise ValueError(f"split must be one of {', '.join(SPLITS)}, got {split!r}")
    choice = LayoutChoice(split, difficulty)
    layout_config(task_config(task, choice))  # a bad difficulty fails here, before any folder or worker
    return choice


def task_config(task: str, layouts: LayoutChoice | None = None) -> dict[str, Any]:
    """The full configuration of a task's env (vehicle and scene YAML; a procedural task's layouts)."""
    if task not in TASK_IDS:
        raise ValueError(f"unknown task {task!r}; known: {', '.join(TASK_IDS)}")
    if task in LAYOUT_TASKS and layouts is None:
        layouts = LayoutChoice()
    return build_env_config(
        ENV_IDS[TASK_IDS[task]][1],
        None,
        None if layouts is None else layouts.split,
        None if layouts is None else layouts.difficulty,
    )


def observed_channels(
    task: str, sensing_channels: Sequence[str], layouts: LayoutChoice | None = None, chosen: Sequence[str] = ()
) -> list[str]:
    """The channels an env of ``task`` observes for a policy that reads ``sensing_channels``: ``chosen``
    (default: the task config's), then those the policy reads beyond them."""
    observed = list(chosen) or list(task_config(task, layouts)["observations"]["channels"])
    return observed + [name for name in sensing_channels if name not in observed]


def path_change(path: np.ndarray, rerun: np.ndarray) -> float:
    """Mean distance (m) from each point of ``path`` (k, 3) to the nearest point of ``rerun`` (j, 3)."""
    from scipy.spatial import cKDTree

    return float(np.mean(cKDTree(rerun).query(path)[0]))


def task_env_info(task: str) -> dict[str, float]:
    """What the policies need to know of a task's env: ``max_speed`` (m/s), ``control_hz``, ``d_max`` (m)."""
    config = task_config(task)
    return {
        "max_speed": float(config["env"]["max_speed"]),
        "control_hz": float(config["control"]["position"]["rate_hz"]),
        "d_max": float(config["proximity"]["d_max"]),
    }


def run_episode(
    task: str,
    policy_spec: str,
    seed: int,
    episode: int,
    models: str | Path | None = None,
    agents: str | Path | None = None,
    obstacles: bool = True,
    render: bool = False,
    config: Any = None,
    layouts: LayoutChoice | None = None,
    _cache: dict | None = None,
) -> tuple[EpisodeResult, list]:
    """One episode of ``policy_spec`` on ``task``; returns the result and the frames (if ``render``).
    ``obstacles=False`` flies it with every movable obstacle removed (the paper's red runs).
    ``config`` overrides ``assets/avoidance.yaml`` for the potential-field policies; ``layouts`` are
    a procedural task's (default: the test split)."""
    env_id = TASK_IDS[task]
    if task in LAYOUT_TASKS and layouts is None:
        layouts = LayoutChoice()
    # everything the env and the policy are built from (a worker's cache outlives one benchmark)
    key = (
        task,
        policy_spec,
        render,
        layouts,
        str(models),
        str(agents),
        json.dumps(config, sort_keys=True, default=str),
    )
    cache = {} if _cache is None else _cache
    if key not in cache:
        policy = make_policy(policy_spec, task, task_env_info(task), models=models, agents=agents, config=config)
        kwargs: dict[str, Any] = {"oracle": policy.needs_oracle}
        if policy.sensing_channels:  # what the policy reads beyond the task's channels
            kwargs["config"] = {"observations": {"channels": observed_channels(task, policy.sensing_channels, layouts)}}
        if layouts is not None:
            kwargs.update(layout_split=layouts.split, difficulty=layouts.difficulty)
        if render:
            kwargs.update(render_mode="rgb_array", camera_name="overview", width=360, height=270)
        cache[key] = (gym.make(env_id, **kwargs), policy)
    env, policy = cache[key]
    obs, info = env.reset(seed=seed + episode, options=None if obstacles else {"without_obstacles": True})
    policy.reset(obs, info)
    base = env.unwrapped
    sim = base.simulator
    offsets, yaws = sim.datas[0].mocap_pos.copy(), yaw_of_quat(sim.datas[0].mocap_quat)
    goals = base.task.goals[0].copy()
    layout = -1 if base.layout is None else int(base.layout.layout_id)
    split = "" if base.layout is None else str(base.layout.split)
    positions = [info["position"].copy()]
    clearance = min(info["d_ground"], info["d_ceiling"], info["d_wall"])
    frames = [env.render()] if render else []
    success = collision = False
    time_to_goal, steps = math.nan, 0
    while True:
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        steps += 1
        positions.append(info["position"].copy())
        clearance = min(clearance, info["d_ground"], info["d_ceiling"], info["d_wall"])
        collision |= info["collision"]
        if render and steps % 4 == 0:  # 5 frames per simulated second
            frames.append(env.render())
        if info["is_success"]:
            success, time_to_goal = True, info["time"]
        if terminated or truncated:
            break
    trajectory = np.array(positions)
    result = EpisodeResult(
        task,
        policy.label,
        episode,
        seed + episode,
        success,
        collision,
        float(clearance),
        float(time_to_goal),
        float(np.linalg.norm(np.diff(trajectory, axis=0), axis=1).sum()),
        steps,
        layout,
        split,
        trajectory=trajectory,
        obstacle_offsets=offsets,
        obstacle_yaws=yaws,
        goals=goals,
    )
    return result, frames
