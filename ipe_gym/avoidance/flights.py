"""Guided training flights: a policy flies a goal task's episodes and the dataset recorder writes
them, with the columns of ``ipe-gym collect`` (``ipe-gym collect --pilot NAME``).

The temporal estimator needs flights near *combinations* of surfaces: ramp to platform, platform
under a ceiling, wall corners. A precomputed trajectory cannot fly those without knowing the
layout, so here a policy flies them (by default ``pf-oracle`` on the procedural layouts' **train**
split, so no test layout is seen). Its field keeps the vehicle at a few rotor radii from the
surfaces, the range an estimator must get right. On top of its action the pilot adds:

- a vertical dither of ``dither`` m at ``dither_hz`` (the motion that tells a ground from a
  ceiling, as in the estimator's other flights), unless the pilot dithers on its own
  (``Policy.dither``, e.g. ``pf-temporal`` at its estimator's trained dither): two dithers at one
  frequency and random phases would add to anything from their difference to their sum;
- a wander: an Ornstein-Uhlenbeck velocity of ``wander`` m/s standard deviation and 2 s
  correlation time, drawn from the episode's seed, so flights do not all follow the field's path.

Episode k is reset with seed ``seed + k`` and is trial k of the dataset. The file is written once,
atomically, when every episode is flown; an existing file of the same collection is kept, one of
another refused unless ``overwrite``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pyarrow as pa
from tqdm import tqdm

import ipe_gym
from ipe_gym.avoidance.episodes import LayoutChoice, observed_channels, task_env_info
from ipe_gym.avoidance.policies import make_policy
from ipe_gym.config import refuse_given
from ipe_gym.data.collection import METADATA_KEY, FlightRecorder, finished_collection, write_table
from ipe_gym.envs import LAYOUT_TASKS, TASK_IDS, task_of_env
from ipe_gym.envs.base import ipe_env
from ipe_gym.runs import output_lock

WANDER_TIME = 2.0  # s, correlation time of the wander
PILOT_DITHER = 0.01  # m, the dither added to a pilot that flies none of its own


def goal_task(env_id: str) -> str:
    """The benchmark task whose env is ``env_id``; a ValueError names the goal-task envs otherwise."""
    task = task_of_env(env_id)
    if task is None:
        raise ValueError(
            f"a pilot flies a goal task: --env must be one of {', '.join(TASK_IDS.values())}, got {env_id!r}"
        )
    return task


def collect_guided(
    env_id: str,
    out: str | Path,
    pilot: str = "pf-oracle",
    episodes: int = 20,
    seed: int = 0,
    split: str | None = None,
    difficulty: int | None = None,
    channels: Sequence[str] | None = None,
    dither: float | None = None,
    dither_hz: float = 0.5,
    wander: float = 0.05,
    models: str | Path | None = None,
    agents: str | Path | None = None,
    progress: bool = True,
    overwrite: bool = False,
    trajectory_options: Mapping[str, bool] | None = None,
) -> Path:
    """Fly ``episodes`` episodes of ``pilot`` (a policy spec) on the goal task of ``env_id`` and write them to ``out``.

    ``channels``: the sensing channels recorded (default: the env config's). ``split`` (default:
    train) and ``difficulty`` choose a procedural task's layouts; a fixed task refuses them.
    ``trajectory_options``: ``ipe-gym collect``'s options of a trajectory collection (``--trajectory``,
    ``--yaws``, ...), each with whether it was given with ``--pilot``; a given one is refused with a
    ValueError before anything flies, as the pilot flies the goal task's episodes.
    ``dither``: m, added to the pilot's actions; None: ``PILOT_DITHER`` (0.01), or none to a pilot that
    dithers on its own, to which a nonzero one is refused. The dataset records both (``dither`` and,
    when the pilot dithers, ``pilot_dither``).
    """
    refuse_given(trajectory_options, "--pilot", "the pilot flies the goal task's episodes")
    task = goal_task(env_id)
    if task not in LAYOUT_TASKS and (split is not None or difficulty is not None):
        raise ValueError(
            f"split and difficulty choose the layouts of {', '.join(LAYOUT_TASKS)}; the {task} task has none"
        )
    split = split or "train"
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be a whole number >= 1, got {episodes!r}")
    for name, value in (("dither", dither), ("dither_hz", dither_hz), ("wander", wander)):
        if value is not None and not (math.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    info_env = task_env_info(task)
    policy = make_policy(pilot, task, info_env, models=models, agents=agents)
    if policy.dither > 0 and dither:
        raise ValueError(
            f"the pilot {pilot} flies its own {policy.dither:g} m dither, and --dither {dither:g} would add a "
            "second at the same frequency: leave --dither out"
        )
    if dither is None:
        dither = 0.0 if policy.dither > 0 else PILOT_DITHER
    layouts = LayoutChoice(split, difficulty) if task in LAYOUT_TASKS else None
    # the env observes, and the dataset records, what the pilot reads too, as the benchmark's env does
    chosen = observed_channels(task, policy.sensing_channels, layouts, channels or ())
    out = Path(out)
    spec = {
        "env_id": env_id,
        "pilot": pilot,
        "episodes": episodes,
        "seed": int(seed),
        "layouts": None if layouts is None else {"split": split, "difficulty": difficulty},
        "channels": chosen,
        "dither": dither,
        "dither_hz": dither_hz,
        "wander": wander,
        "models": None if models is None else str(models),
        **({"agents": str(agents)} if agents is not None else {}),  # only when set, as below
        "package_version": ipe_gym.__version__,
        # only when set, so that a collection from before the key compares equal
        **({"pilot_dither": float(policy.dither)} if policy.dither > 0 else {}),
    }
    spec = json.loads(json.dumps(spec))
    with output_lock(out):
        if out.exists() and finished_collection(out, spec, overwrite):
            return out
        kwargs: dict[str, Any] = {"oracle": policy.needs_oracle, "config": {"observations": {"channels": chosen}}}
        if layouts is not None:
            kwargs.update(layout_split=split, difficulty=difficulty)
        env = gym.make(env_id, **kwargs)
        base = ipe_env(env)
        dt, max_speed = base.simulator.control_dt, info_env["max_speed"]
        steps = int((env.spec and env.spec.max_episode_steps) or 2000)
        tables = []
        for k in tqdm(range(episodes), desc=f"flying {pilot} on {task}", unit="episode", disable=not progress):
            rng = np.random.default_rng([seed, k])
            obs, info = env.reset(seed=seed + k)
            policy.reset(obs, info)
            recorder = FlightRecorder(base, steps + 1)
            recorder.record(0, obs, info)
            phase, drift, rows = rng.uniform(0, 2 * np.pi), np.zeros(3), 1
            decay = math.exp(-dt / WANDER_TIME)
            for step in range(steps):
                drift = decay * drift + wander * math.sqrt(1 - decay**2) * rng.standard_normal(3)
                extra = drift.copy()
                extra[2] += dither * 2 * np.pi * dither_hz * math.cos(2 * np.pi * dither_hz * step * dt + phase)
                action = np.clip(policy.act(obs) + extra / max_speed, -1.0, 1.0).astype(np.float32)
                obs, reward, terminated, truncated, info = env.step(action)
                recorder.record(step + 1, obs, info, action, float(reward), terminated)
                rows += 1
                if terminated or truncated:
                    break
            tables.append(recorder.table(0, rows, k))
        env.close()
        metadata = {
            **spec,
            "trajectory": f"guided:{pilot}",
            "trials": episodes,
            "config": base.config,
            "vehicle": base.config["vehicle"],
            "rotor_radius": base.rotor_radius,
            "d_max": base.d_max,
            "control_frequency": base.control_frequency,
            "trajectory_far_ratio": None,
        }
        table = pa.concat_tables(tables)
        table = table.replace_schema_metadata({METADATA_KEY: json.dumps(metadata, default=str).encode()})
        out.parent.mkdir(parents=True, exist_ok=True)
        write_table(table, out)
    return out
