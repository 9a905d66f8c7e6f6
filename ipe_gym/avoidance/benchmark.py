"""Benchmark avoidance policies on the goal tasks (``ipe-gym benchmark``).

Episode k of every policy is reset with seed ``seed + k``, so all policies meet the same starts and
obstacle placements, and a result does not depend on how episodes were spread over workers.
Per task and policy the summary gives, with 95 % confidence intervals (Wilson for rates, Student t
for means):

- success rate (the last goal reached) and collision rate;
- minimum clearance: the smallest rotor-hub distance to any surface over the episode (m; the
  distances are the env's, capped at ``proximity.d_max``), mean over episodes;
- time to goal (s) and path length (m, of the centre of mass), over the successful episodes.

- memorisation: every episode is flown again with the obstacles removed (the same seed: the same
  start, goals and noise, every movable obstacle parked; reset option ``without_obstacles``).
  The *path change* is the mean distance (m) from each point of the episode's path to the nearest
  point of its rerun's. A policy that senses changes its path as much as the oracle field does; one
  that flies the same detour with nothing there (a memorised route) or flies blind changes it not
  at all. The memorisation score is ``1 - change / change of pf-oracle`` on the same episodes,
  clipped to [0, 1]: 0 responds as the oracle does, 1 not at all. pf-oracle is flown as the
  reference even when not asked for (it is then not a row of the table).

A procedural task (:data:`ipe_gym.envs.LAYOUT_TASKS`) draws every episode's layout from the
``split`` given (``test`` by default, so a policy trained on ``train`` meets unseen layouts).

Files in ``<out>/<task>/``: ``episodes.csv`` (one row per episode), ``summary.csv``,
``summary.md``, ``summary.json``, ``trajectories.png`` (top and side views like Fig. 8: each
policy's first episodes with obstacles and their reruns without, every obstacle in its pose; a
procedural task draws the first episodes' layouts one per column) and, asked for, ``episode.gif`` (an
``rgb_array`` video of one episode). Every file is written atomically.
"""

from __future__ import annotations

import concurrent.futures
import csv
import hashlib
import io
import json
import math
import os
import shutil
import zipfile
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from scipy import stats
from tqdm import tqdm

import ipe_gym  # noqa: F401  (registers the env ids)
from ipe_gym.atomic import write_bytes
from ipe_gym.avoidance.policies import make_policy
from ipe_gym.envs import ENV_IDS, LAYOUT_TASKS, TASK_IDS
from ipe_gym.layouts import SPLITS, build_env_config, layout_config
from ipe_gym.obstacles import outlines, yaw_of_quat
from ipe_gym.runs import file_sha256, output_lock, read_json, worker_pool

PLOTTED_EPISODES = 5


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
            raise ValueError(f"--split and --difficulty apply to the procedural tasks ({', '.join(LAYOUT_TASKS)}); "
                             f"task {task!r} has a fixed layout")
        return None
    split = "test" if split is None else split
    if split not in SPLITS:
        raise ValueError(f"split must be one of {', '.join(SPLITS)}, got {split!r}")
    choice = LayoutChoice(split, difficulty)
    layout_config(task_config(task, choice))  # a bad difficulty fails here, before any folder or worker
    return choice


def task_config(task: str, layouts: LayoutChoice | None = None) -> dict[str, Any]:
    """The full configuration of a task's env (vehicle and scene YAML; a procedural task's layouts)."""
    if task in LAYOUT_TASKS and layouts is None:
        layouts = LayoutChoice()
    return build_env_config(ENV_IDS[TASK_IDS[task]][1], None, None if layouts is None else layouts.split,
                            None if layouts is None else layouts.difficulty)


def path_change(path: np.ndarray, rerun: np.ndarray) -> float:
    """Mean distance (m) from each point of ``path`` (k, 3) to the nearest point of ``rerun`` (j, 3)."""
    from scipy.spatial import cKDTree

    return float(cKDTree(rerun).query(path)[0].mean())


def task_env_info(task: str) -> dict[str, float]:
    """What the policies need to know of a task's env: ``max_speed`` (m/s), ``control_hz``, ``d_max`` (m)."""
    config = task_config(task)
    return {"max_speed": float(config["env"]["max_speed"]), "control_hz": float(config["control"]["position"]["rate_hz"]),
            "d_max": float(config["proximity"]["d_max"])}


def run_episode(task: str, policy_spec: str, seed: int, episode: int, models=None, agents=None,
                obstacles: bool = True, render: bool = False, config=None, layouts: LayoutChoice | None = None,
                _cache: dict | None = None) -> tuple[EpisodeResult, list]:
    """One episode of ``policy_spec`` on ``task``; returns the result and the frames (if ``render``).
    ``obstacles=False`` flies it with every movable obstacle removed (the paper's red runs).
    ``config`` overrides ``assets/avoidance.yaml`` for the potential-field policies; ``layouts`` are
    a procedural task's (default: the test split)."""
    env_id = TASK_IDS[task]
    if task in LAYOUT_TASKS and layouts is None:
        layouts = LayoutChoice()
    # everything the env and the policy are built from (a worker's cache outlives one benchmark)
    key = (task, policy_spec, render, layouts, str(models), str(agents), json.dumps(config, sort_keys=True, default=str))
    cache = {} if _cache is None else _cache
    if key not in cache:
        policy = make_policy(policy_spec, task, task_env_info(task), models=models, agents=agents, config=config)
        kwargs: dict[str, Any] = {"oracle": policy.needs_oracle}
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
    result = EpisodeResult(task, policy.label, episode, seed + episode,
                           success, collision, float(clearance), float(time_to_goal),
                           float(np.linalg.norm(np.diff(trajectory, axis=0), axis=1).sum()), steps, layout,
                           trajectory=trajectory, obstacle_offsets=offsets, obstacle_yaws=yaws, goals=goals)
    return result, frames


_WORKER_CACHE: dict = {}


def _worker(job: tuple) -> EpisodeResult:
    task, spec, seed, episode, models, agents, obstacles, config, layouts = job
    return run_episode(task, spec, seed, episode, models, agents, obstacles, config=config, layouts=layouts,
                       _cache=_WORKER_CACHE)[0]


def _init_worker() -> None:
    import torch

    torch.set_num_threads(1)  # one process per core already


def wilson(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a rate."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def mean_interval(values: Sequence[float]) -> tuple[float, float, float]:
    """Mean and its 95 % Student-t interval (nan bounds below two values)."""
    values = np.asarray([v for v in values if np.isfinite(v)], dtype=float)
    if values.size == 0:
        return (math.nan, math.nan, math.nan)
    mean = float(values.mean())
    if values.size < 2:
        return (mean, math.nan, math.nan)
    half = float(stats.t.ppf(0.975, values.size - 1) * values.std(ddof=1) / math.sqrt(values.size))
    return (mean, mean - half, mean + half)


def memorisation_score(change: float, oracle_change: float) -> float:
    """``1 - change / oracle_change`` clipped to [0, 1] (module docstring); nan without a reference."""
    if not (np.isfinite(change) and np.isfinite(oracle_change)) or oracle_change <= 0:
        return math.nan
    return float(np.clip(1.0 - change / oracle_change, 0.0, 1.0))


def summarize(results: Sequence[EpisodeResult], oracle_change: float = math.nan) -> dict[str, Any]:
    """A policy's summary over its episodes; ``oracle_change`` (m) is pf-oracle's mean path change."""
    n = len(results)
    successes = sum(r.success for r in results)
    collisions = sum(r.collision for r in results)
    won = [r for r in results if r.success]
    change = mean_interval([r.path_change for r in results])
    return {
        "episodes": n,
        "success_rate": successes / n, "success_ci": wilson(successes, n),
        "collision_rate": collisions / n, "collision_ci": wilson(collisions, n),
        "min_clearance": mean_interval([r.min_clearance for r in results]),
        "time_to_goal": mean_interval([r.time_to_goal for r in won]),
        "path_length": mean_interval([r.path_length for r in won]),
        "path_change": change, "oracle_path_change": oracle_change,
        "memorisation": memorisation_score(change[0], oracle_change),
    }


def _fmt_rate(rate: float, ci: tuple[float, float]) -> str:
    return f"{100 * rate:.0f} % [{100 * ci[0]:.0f}, {100 * ci[1]:.0f}]"


def _fmt_mean(m: tuple[float, float, float], scale: float = 1.0, digits: int = 2) -> str:
    if not np.isfinite(m[0]):
        return "-"
    if not np.isfinite(m[1]):
        return f"{scale * m[0]:.{digits}f}"
    return f"{scale * m[0]:.{digits}f} [{scale * m[1]:.{digits}f}, {scale * m[2]:.{digits}f}]"


HEADER = ("policy", "episodes", "success", "collision", "min clearance (mm)", "time to goal (s)", "path length (m)",
          "path change (mm)", "memorisation")


def table_rows(summaries: dict[str, dict[str, Any]]) -> list[tuple[str, ...]]:
    return [(name, str(s["episodes"]), _fmt_rate(s["success_rate"], s["success_ci"]),
             _fmt_rate(s["collision_rate"], s["collision_ci"]), _fmt_mean(s["min_clearance"], 1000, 0),
             _fmt_mean(s["time_to_goal"], 1, 1), _fmt_mean(s["path_length"], 1, 2),
             _fmt_mean(s["path_change"], 1000, 0), "-" if not np.isfinite(s["memorisation"]) else f"{s['memorisation']:.2f}")
            for name, s in summaries.items()]


def _task_label(task: str, layouts: LayoutChoice | None) -> str:
    return f"{task} ({TASK_IDS[task]}{'' if layouts is None else f', {layouts.label()}'})"


def format_table(task: str, summaries: dict[str, dict[str, Any]], layouts: LayoutChoice | None = None) -> str:
    rows = [HEADER] + table_rows(summaries)
    widths = [max(len(r[k]) for r in rows) for k in range(len(HEADER))]
    lines = [f"task {_task_label(task, layouts)}; 95 % intervals in brackets"]
    lines += ["  ".join(cell.ljust(w) for cell, w in zip(row, widths)) for row in rows]
    return "\n".join(lines)


REFERENCE = "pf-oracle"  # the policy whose path change the memorisation score compares with


def benchmark(task: str, policies: Sequence[str], episodes: int, out: str | Path, seed: int = 0,
              workers: int | None = None, models: str | Path | None = None, agents: str | Path | None = None,
              video: bool = False, config=None, progress: bool = True,
              split: str | None = None, difficulty: int | None = None) -> dict[str, dict[str, Any]]:
    """Run every policy for ``episodes`` episodes on ``task``; write the files of the module docstring.
    ``config`` (mapping or YAML path) overrides ``assets/avoidance.yaml`` (r_o, s_o, beta_o, ...);
    ``split`` and ``difficulty`` choose a procedural task's layouts (default the test split at the
    scene's difficulty; an error for a fixed task)."""
    if task not in TASK_IDS:
        raise ValueError(f"unknown task {task!r}; known: {', '.join(TASK_IDS)}")
    if episodes < 1:
        raise ValueError("episodes must be >= 1")
    layouts = layout_choice(task, split, difficulty)
    policies = list(dict.fromkeys(policies))
    flown = policies + ([REFERENCE] if REFERENCE not in policies else [])
    # build each policy once here, so a missing model or agent fails before any worker starts
    env_info = task_env_info(task)
    names = {spec: make_policy(spec, task, env_info, models=models, agents=agents, config=config).label
             for spec in flown}
    if len(set(names.values())) != len(names):
        names = {spec: spec for spec in flown}
    jobs = [(task, spec, seed, k, models, agents, obstacles, config, layouts)
            for obstacles in (True, False) for spec in flown for k in range(episodes)]
    folder = Path(out) / task
    with output_lock(folder):
        identity = _identity(task, seed, flown, models, agents, config, layouts)
        results = _run_jobs(folder, jobs, identity, workers, progress)
        for job, result in zip(jobs, results):
            result.policy = names[job[1]]
        half = len(jobs) // 2
        with_obstacles, free = results[:half], results[half:]
        for r, rerun in zip(with_obstacles, free):
            r.path_change = path_change(r.trajectory, rerun.trajectory)
        reference = mean_interval([r.path_change for r in with_obstacles if r.policy == names[REFERENCE]])[0]
        shown = [r for r in with_obstacles if r.policy in {names[spec] for spec in policies}]
        summaries = {names[spec]: summarize([r for r in shown if r.policy == names[spec]], reference)
                     for spec in policies}
        _write_files(folder, task, shown, summaries, seed, layouts)
        plot_trajectories(folder / "trajectories.png", task, shown,
                          [r for r in free if r.policy in {names[spec] for spec in policies}], layouts)
        if video:
            _, frames = run_episode(task, policies[0], seed, 0, models, agents, render=True, config=config,
                                    layouts=layouts)
            write_gif(folder / "episode.gif", frames, fps=10)  # twice real time
        shutil.rmtree(_parts_folder(folder), ignore_errors=True)  # the files above now hold every episode
    print(format_table(task, summaries, layouts))
    return summaries


# ---- finished episodes survive an interruption ---------------------------------------------------

def _parts_folder(folder: Path) -> Path:
    return folder / "episodes.parts"


def _folder_sha256(path: str | Path | None) -> str | None:
    """One hash of every file under a models or agents folder (or of one file): what the policies load."""
    if path is None:
        return None
    path = Path(path)
    if path.is_file():
        return file_sha256(path)
    digest = hashlib.sha256()
    for file in sorted(p for p in path.rglob("*") if p.is_file() and not p.name.startswith(".")):
        digest.update(f"{file.relative_to(path)}\0{file_sha256(file)}\n".encode())
    return digest.hexdigest()


def _identity(task: str, seed: int, policies: Sequence[str], models, agents, config,
              layouts: LayoutChoice | None) -> dict[str, Any]:
    """What an episode's result depends on besides its policy and index: a resume reuses stored
    episodes only if all of it is unchanged (an agent named by ``ppo=PATH`` included)."""
    from ipe_gym.avoidance.potential_field import load_avoidance_config

    named = {spec: _folder_sha256(spec.partition("=")[2]) for spec in policies if "=" in spec}
    return json.loads(json.dumps({"task": task, "layouts": None if layouts is None else asdict(layouts), "seed": seed, "models_sha256": _folder_sha256(models),
                                  "agents_sha256": _folder_sha256(agents), "named_agents_sha256": named,
                                  "config": load_avoidance_config(config), "package_version": ipe_gym.__version__},
                                 default=str))


def _episode_path(parts: Path, job: tuple) -> Path:
    _, spec, _, episode, _, _, obstacles, _, _ = job
    tag = hashlib.sha256(spec.encode()).hexdigest()[:12]  # a spec may hold a path: not a file name
    return parts / f"{tag}_{'obstacles' if obstacles else 'free'}_{episode:05d}.npz"


EPISODE_SCALARS = ("task", "policy", "episode", "seed", "success", "collision", "min_clearance", "time_to_goal",
                   "path_length", "steps", "layout")
EPISODE_ARRAYS = ("trajectory", "obstacle_offsets", "obstacle_yaws", "goals")


def _save_episode(path: Path, result: EpisodeResult) -> None:
    buffer = io.BytesIO()
    np.savez(buffer, **{k: getattr(result, k) for k in EPISODE_ARRAYS},
             **{k: np.asarray(getattr(result, k)) for k in EPISODE_SCALARS})
    write_bytes(path, buffer.getvalue())


def _load_episode(path: Path) -> EpisodeResult | None:
    try:
        with np.load(path, allow_pickle=False) as saved:
            values = {k: saved[k].item() for k in EPISODE_SCALARS}
            return EpisodeResult(**values, **{k: saved[k] for k in EPISODE_ARRAYS})
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None  # damaged: fly that episode again


def _run_jobs(folder: Path, jobs: list[tuple], identity: dict[str, Any], workers: int | None,
              progress: bool) -> list[EpisodeResult]:
    """Every job's result, in job order. Each episode is stored in ``episodes.parts/`` as it
    finishes, so an interrupted benchmark resumes without flying finished episodes again."""
    parts = _parts_folder(folder)
    manifest = parts / "manifest.json"
    if parts.exists():
        stored = read_json(manifest, "benchmark manifest") if manifest.is_file() else None
        if stored != identity:  # stored episodes of other models, agents or settings are not this run's
            shutil.rmtree(parts)
    if not parts.exists():
        parts.mkdir(parents=True)
        write_bytes(manifest, json.dumps(identity, indent=1).encode())
    results: dict[int, EpisodeResult] = {}
    for index, job in enumerate(jobs):
        stored = _load_episode(_episode_path(parts, job)) if _episode_path(parts, job).is_file() else None
        if stored is not None:
            results[index] = stored
    pending = [index for index in range(len(jobs)) if index not in results]
    bar = tqdm(total=len(jobs), initial=len(results), desc=f"benchmark {jobs[0][0]}", unit="episode", disable=not progress)

    def save(index: int, result: EpisodeResult) -> None:
        _save_episode(_episode_path(parts, jobs[index]), result)
        results[index] = result
        bar.update()

    workers = max(1, min(workers or os.cpu_count() or 1, len(pending) or 1))
    try:
        if workers == 1:
            _init_worker()
            for index in pending:
                save(index, _worker(jobs[index]))
        else:
            with worker_pool(workers, initializer=_init_worker) as pool:
                futures = {pool.submit(_worker, jobs[index]): index for index in pending}
                for future in concurrent.futures.as_completed(futures):
                    save(futures[future], future.result())
    finally:
        bar.close()
    return [results[index] for index in range(len(jobs))]


def _write_files(folder: Path, task: str, results: Sequence[EpisodeResult], summaries: dict, seed: int,
                 layouts: LayoutChoice | None) -> None:
    text = io.StringIO()
    fields = [k for k in asdict(results[0]) if k not in EPISODE_ARRAYS]
    writer = csv.DictWriter(text, fieldnames=fields)
    writer.writeheader()
    for r in results:
        writer.writerow({k: getattr(r, k) for k in fields})
    write_bytes(folder / "episodes.csv", text.getvalue().encode())
    text = io.StringIO()
    writer = csv.writer(text)
    writer.writerow(HEADER)
    writer.writerows(table_rows(summaries))
    write_bytes(folder / "summary.csv", text.getvalue().encode())
    rows = [HEADER] + table_rows(summaries)
    md = [f"# Benchmark: {_task_label(task, layouts)}, seed {seed}", "",
          "| " + " | ".join(HEADER) + " |", "|" + " --- |" * len(HEADER)]
    md += ["| " + " | ".join(row) + " |" for row in rows[1:]]
    md += ["", "95 % intervals in brackets (Wilson for rates, Student t for means); time to goal and path length "
               "over successful episodes; clearance is the smallest rotor-hub distance to any surface.",
           "Path change: mean distance from each point of an episode's path to its rerun's with the obstacles "
           "removed; memorisation = 1 - change / pf-oracle's change (0 responds as the oracle does, 1 flies the "
           "same path with nothing there: a memorised route, or no sensing at all)."]
    write_bytes(folder / "summary.md", ("\n".join(md) + "\n").encode())
    write_bytes(folder / "summary.json", json.dumps({"task": task, "env_id": TASK_IDS[task],
                                                       "layouts": None if layouts is None else asdict(layouts),
                                                       "seed": seed, "policies": summaries}, indent=2).encode())


def draw_obstacles(top: Any, side: Any, config: dict, offsets: np.ndarray, yaws: np.ndarray | None = None) -> None:
    """Grey patches of the scene's obstacles, placed by ``offsets`` (n_movable, 3) m and ``yaws``
    (n_movable,) rad as the mocap bodies were, on a top (x-y) and a side (x-z) matplotlib axes; each
    type draws itself (:meth:`ipe_gym.obstacles.Obstacle.outline`)."""
    from matplotlib.patches import Polygon

    for _, poly_top, poly_side in outlines(config["scene"]["obstacles"], offsets, yaws):
        top.add_patch(Polygon(poly_top, closed=True, color="0.6", alpha=0.5))
        side.add_patch(Polygon(poly_side, closed=True, color="0.6", alpha=0.5))


def plot_trajectories(path: Path, task: str, results: Sequence[EpisodeResult], free: Sequence[EpisodeResult],
                      layouts: LayoutChoice | None = None) -> None:
    """Top (x-y) and side (x-z) views per policy, like Fig. 8: blue with obstacles, red dashed the
    same episodes without. A fixed task overlays the first episodes; a procedural one draws episode
    0 alone, since every episode has its own layout."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    config = task_config(task, layouts)
    shown = 1 if task in LAYOUT_TASKS else PLOTTED_EPISODES
    policies = list(dict.fromkeys(r.policy for r in results))
    fig, axes = plt.subplots(2, len(policies), figsize=(max(7.0, 4.2 * len(policies)), 6.5), squeeze=False,
                             constrained_layout=True)
    low, high = config["scene"]["arena"]["low"], config["scene"]["arena"]["high"]
    for col, name in enumerate(policies):
        top, side = axes[0, col], axes[1, col]
        mine = [r for r in results if r.policy == name]
        reruns = {r.episode: r for r in free if r.policy == name}
        draw_obstacles(top, side, config, mine[0].obstacle_offsets, mine[0].obstacle_yaws)
        for k, r in enumerate(mine[:shown]):
            style = dict(color="tab:blue", lw=1.2 if k == 0 else 0.6, alpha=1.0 if k == 0 else 0.5)
            top.plot(r.trajectory[:, 0], r.trajectory[:, 1], **style)
            side.plot(r.trajectory[:, 0], r.trajectory[:, 2], **style)
            end = "x" if r.collision else ("o" if r.success else "s")
            top.plot(*r.trajectory[-1, :2], end, color="tab:blue", ms=5)
            rerun = reruns.get(r.episode)
            if rerun is not None:
                dashed = dict(color="tab:red", lw=1.0 if k == 0 else 0.6, ls="--", alpha=1.0 if k == 0 else 0.5)
                top.plot(rerun.trajectory[:, 0], rerun.trajectory[:, 1], **dashed)
                side.plot(rerun.trajectory[:, 0], rerun.trajectory[:, 2], **dashed)
        goals = mine[0].goals
        top.plot(goals[:, 0], goals[:, 1], "*", color="tab:green", ms=10)
        side.plot(goals[:, 0], goals[:, 2], "*", color="tab:green", ms=10)
        summary = summarize(mine)
        top.set_title(f"{name}: success {100 * summary['success_rate']:.0f} %, collision {100 * summary['collision_rate']:.0f} %",
                      fontsize=9)
        top.set_xlim(low[0], high[0])
        top.set_ylim(low[1], high[1])
        top.set_aspect("equal")
        side.set_xlim(low[0], high[0])
        side.set_ylim(0, min(high[2], max(1.0, float(np.max([r.trajectory[:, 2].max() for r in mine])) + 0.3)))
        top.set_xlabel("x (m)")
        top.set_ylabel("y (m)")
        side.set_xlabel("x (m)")
        side.set_ylabel("z (m)")
    which = ("episode 0 (its layout)" if shown == 1 else
             f"first {min(PLOTTED_EPISODES, len(results) // len(policies))} episodes")
    fig.suptitle(f"{_task_label(task, layouts)}: blue with obstacles ({which}; x collision, o success),\n"
                 "red dashed the same episodes without obstacles; goals green", fontsize=10)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    write_bytes(path, buffer.getvalue())


def write_gif(path: Path, frames: Sequence[np.ndarray], fps: int = 10) -> None:
    """An animated GIF of ``rgb_array`` frames, written atomically."""
    from PIL import Image

    if not frames:
        raise ValueError("no frames to write")
    images = [Image.fromarray(np.asarray(f)) for f in frames]
    buffer = io.BytesIO()
    images[0].save(buffer, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    write_bytes(path, buffer.getvalue())
