"""Benchmark avoidance policies on the goal tasks (``ipe-gym benchmark``).

Episode k of every policy is reset with seed ``seed + k``, so all policies meet the same starts and
obstacle placements, and a result does not depend on how episodes were spread over workers.
Per task and policy the summary gives, with 95 % confidence intervals (Wilson for rates, Student t
for means):

- success rate (the last goal reached) and collision rate;
- minimum clearance: the smallest rotor-hub distance to any surface over the episode (m; the
  distances are the env's, capped at ``proximity.d_max``), mean over episodes;
- time to goal (s) and path length (m, of the centre of mass), over the successful episodes.

Files in ``<out>/<task>/``: ``episodes.csv`` (one row per episode), ``summary.csv``,
``summary.md``, ``summary.json``, ``trajectories.png`` (top and side views like Fig. 8, each
policy's first episodes with obstacles, and its episode 0 with the obstacles removed) and, asked
for, ``episode.gif`` (an ``rgb_array`` video of one episode). Every file is written atomically.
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
from ipe_gym.config import build_config
from ipe_gym.envs import ENV_IDS, TASK_IDS
from ipe_gym.obstacles import outlines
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
    trajectory: np.ndarray = field(repr=False)  # (steps + 1, 3) m
    obstacle_offsets: np.ndarray = field(repr=False)  # (n_mocap, 3) m


def task_config(task: str) -> dict[str, Any]:
    """The full configuration of a task's env (vehicle and scene YAML)."""
    return build_config(ENV_IDS[TASK_IDS[task]][1])


def task_env_info(task: str) -> dict[str, float]:
    """What the policies need to know of a task's env: ``max_speed`` (m/s), ``control_hz``, ``d_max`` (m)."""
    config = task_config(task)
    return {"max_speed": float(config["env"]["max_speed"]), "control_hz": float(config["control"]["position"]["rate_hz"]),
            "d_max": float(config["proximity"]["d_max"])}


def _without_obstacles(task: str) -> dict[str, Any]:
    """A config override keeping only the floor of a task's scene (the paper's red runs)."""
    obstacles = task_config(task)["scene"]["obstacles"]
    return {"scene": {"obstacles": [o for o in obstacles if o["type"] == "ground"]}}


def run_episode(task: str, policy_spec: str, seed: int, episode: int, models=None, agents=None,
                obstacles: bool = True, render: bool = False, config=None,
                _cache: dict | None = None) -> tuple[EpisodeResult, list]:
    """One episode of ``policy_spec`` on ``task``; returns the result and the frames (if ``render``).
    ``config`` overrides ``assets/avoidance.yaml`` for the potential-field policies."""
    env_id = TASK_IDS[task]
    key = (task, policy_spec, obstacles, render)
    cache = {} if _cache is None else _cache
    if key not in cache:
        policy = make_policy(policy_spec, task, task_env_info(task), models=models, agents=agents, config=config)
        kwargs: dict[str, Any] = {"oracle": policy.needs_oracle}
        if not obstacles:
            kwargs["config"] = _without_obstacles(task)
        if render:
            kwargs.update(render_mode="rgb_array", camera_name="overview", width=360, height=270)
        cache[key] = (gym.make(env_id, **kwargs), policy)
    env, policy = cache[key]
    obs, info = env.reset(seed=seed + episode)
    policy.reset(obs, info)
    sim = env.unwrapped.simulator
    offsets = sim.datas[0].mocap_pos.copy()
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
                           float(np.linalg.norm(np.diff(trajectory, axis=0), axis=1).sum()), steps, trajectory, offsets)
    return result, frames


_WORKER_CACHE: dict = {}


def _worker(job: tuple) -> EpisodeResult:
    task, spec, seed, episode, models, agents, obstacles, config = job
    return run_episode(task, spec, seed, episode, models, agents, obstacles, config=config, _cache=_WORKER_CACHE)[0]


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


def summarize(results: Sequence[EpisodeResult]) -> dict[str, Any]:
    n = len(results)
    successes = sum(r.success for r in results)
    collisions = sum(r.collision for r in results)
    won = [r for r in results if r.success]
    return {
        "episodes": n,
        "success_rate": successes / n, "success_ci": wilson(successes, n),
        "collision_rate": collisions / n, "collision_ci": wilson(collisions, n),
        "min_clearance": mean_interval([r.min_clearance for r in results]),
        "time_to_goal": mean_interval([r.time_to_goal for r in won]),
        "path_length": mean_interval([r.path_length for r in won]),
    }


def _fmt_rate(rate: float, ci: tuple[float, float]) -> str:
    return f"{100 * rate:.0f} % [{100 * ci[0]:.0f}, {100 * ci[1]:.0f}]"


def _fmt_mean(m: tuple[float, float, float], scale: float = 1.0, digits: int = 2) -> str:
    if not np.isfinite(m[0]):
        return "-"
    if not np.isfinite(m[1]):
        return f"{scale * m[0]:.{digits}f}"
    return f"{scale * m[0]:.{digits}f} [{scale * m[1]:.{digits}f}, {scale * m[2]:.{digits}f}]"


HEADER = ("policy", "episodes", "success", "collision", "min clearance (mm)", "time to goal (s)", "path length (m)")


def table_rows(summaries: dict[str, dict[str, Any]]) -> list[tuple[str, ...]]:
    return [(name, str(s["episodes"]), _fmt_rate(s["success_rate"], s["success_ci"]),
             _fmt_rate(s["collision_rate"], s["collision_ci"]), _fmt_mean(s["min_clearance"], 1000, 0),
             _fmt_mean(s["time_to_goal"], 1, 1), _fmt_mean(s["path_length"], 1, 2)) for name, s in summaries.items()]


def format_table(task: str, summaries: dict[str, dict[str, Any]]) -> str:
    rows = [HEADER] + table_rows(summaries)
    widths = [max(len(r[k]) for r in rows) for k in range(len(HEADER))]
    lines = [f"task {task} ({TASK_IDS[task]}); 95 % intervals in brackets"]
    lines += ["  ".join(cell.ljust(w) for cell, w in zip(row, widths)) for row in rows]
    return "\n".join(lines)


def benchmark(task: str, policies: Sequence[str], episodes: int, out: str | Path, seed: int = 0,
              workers: int | None = None, models: str | Path | None = None, agents: str | Path | None = None,
              video: bool = False, config=None, progress: bool = True) -> dict[str, dict[str, Any]]:
    """Run every policy for ``episodes`` episodes on ``task``; write the files of the module docstring.
    ``config`` (mapping or YAML path) overrides ``assets/avoidance.yaml`` (r_o, s_o, beta_o, ...)."""
    if task not in TASK_IDS:
        raise ValueError(f"unknown task {task!r}; known: {', '.join(TASK_IDS)}")
    if episodes < 1:
        raise ValueError("episodes must be >= 1")
    policies = list(dict.fromkeys(policies))
    # build each policy once here, so a missing model or agent fails before any worker starts
    env_info = task_env_info(task)
    names = {spec: make_policy(spec, task, env_info, models=models, agents=agents, config=config).label
             for spec in policies}
    if len(set(names.values())) != len(names):
        names = {spec: spec for spec in policies}
    jobs = [(task, spec, seed, k, models, agents, True, config) for spec in policies for k in range(episodes)]
    jobs += [(task, spec, seed, 0, models, agents, False, config) for spec in policies]  # without obstacles
    folder = Path(out) / task
    with output_lock(folder):
        results = _run_jobs(folder, jobs, _identity(task, seed, policies, models, agents, config), workers, progress)
        for job, result in zip(jobs, results):
            result.policy = names[job[1]]
        with_obstacles = results[: len(policies) * episodes]
        free = results[len(policies) * episodes:]
        summaries = {names[spec]: summarize([r for r in with_obstacles if r.policy == names[spec]]) for spec in policies}
        _write_files(folder, task, with_obstacles, summaries, seed)
        plot_trajectories(folder / "trajectories.png", task, with_obstacles, free)
        if video:
            _, frames = run_episode(task, policies[0], seed, 0, models, agents, render=True, config=config)
            write_gif(folder / "episode.gif", frames, fps=10)  # twice real time
        shutil.rmtree(_parts_folder(folder), ignore_errors=True)  # the files above now hold every episode
    print(format_table(task, summaries))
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


def _identity(task: str, seed: int, policies: Sequence[str], models, agents, config) -> dict[str, Any]:
    """What an episode's result depends on besides its policy and index: a resume reuses stored
    episodes only if all of it is unchanged (an agent named by ``ppo=PATH`` included)."""
    from ipe_gym.avoidance.potential_field import load_avoidance_config

    named = {spec: _folder_sha256(spec.partition("=")[2]) for spec in policies if "=" in spec}
    return json.loads(json.dumps({"task": task, "seed": seed, "models_sha256": _folder_sha256(models),
                                  "agents_sha256": _folder_sha256(agents), "named_agents_sha256": named,
                                  "config": load_avoidance_config(config), "package_version": ipe_gym.__version__},
                                 default=str))


def _episode_path(parts: Path, job: tuple) -> Path:
    _, spec, _, episode, _, _, obstacles, _ = job
    tag = hashlib.sha256(spec.encode()).hexdigest()[:12]  # a spec may hold a path: not a file name
    return parts / f"{tag}_{'obstacles' if obstacles else 'free'}_{episode:05d}.npz"


EPISODE_SCALARS = ("task", "policy", "episode", "seed", "success", "collision", "min_clearance", "time_to_goal",
                   "path_length", "steps")


def _save_episode(path: Path, result: EpisodeResult) -> None:
    buffer = io.BytesIO()
    np.savez(buffer, trajectory=result.trajectory, obstacle_offsets=result.obstacle_offsets,
             **{k: np.asarray(getattr(result, k)) for k in EPISODE_SCALARS})
    write_bytes(path, buffer.getvalue())


def _load_episode(path: Path) -> EpisodeResult | None:
    try:
        with np.load(path, allow_pickle=False) as saved:
            values = {k: saved[k].item() for k in EPISODE_SCALARS}
            return EpisodeResult(**values, trajectory=saved["trajectory"], obstacle_offsets=saved["obstacle_offsets"])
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


def _write_files(folder: Path, task: str, results: Sequence[EpisodeResult], summaries: dict, seed: int) -> None:
    text = io.StringIO()
    fields = [k for k in asdict(results[0]) if k not in ("trajectory", "obstacle_offsets")]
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
    md = [f"# Benchmark: {task} ({TASK_IDS[task]}), seed {seed}", "",
          "| " + " | ".join(HEADER) + " |", "|" + " --- |" * len(HEADER)]
    md += ["| " + " | ".join(row) + " |" for row in rows[1:]]
    md += ["", "95 % intervals in brackets (Wilson for rates, Student t for means); time to goal and path length "
               "over successful episodes; clearance is the smallest rotor-hub distance to any surface."]
    write_bytes(folder / "summary.md", ("\n".join(md) + "\n").encode())
    write_bytes(folder / "summary.json", json.dumps({"task": task, "env_id": TASK_IDS[task], "seed": seed,
                                                       "policies": summaries}, indent=2).encode())


def _obstacle_patches(config: dict, offsets: np.ndarray):
    """(type, top-view polygon (k, 2), side-view polygon (k, 2)) per drawn obstacle, moved by offsets
    (each type draws itself: :meth:`ipe_gym.obstacles.Obstacle.outline`)."""
    return outlines(config["scene"]["obstacles"], offsets)


def draw_obstacles(top: Any, side: Any, config: dict, offsets: np.ndarray) -> None:
    """Grey patches of the scene's obstacles, moved by ``offsets`` (n_movable, 3) m, on a top (x-y)
    and a side (x-z) matplotlib axes."""
    from matplotlib.patches import Polygon

    for _, poly_top, poly_side in _obstacle_patches(config, offsets):
        top.add_patch(Polygon(poly_top, closed=True, color="0.6", alpha=0.5))
        side.add_patch(Polygon(poly_side, closed=True, color="0.6", alpha=0.5))


def plot_trajectories(path: Path, task: str, results: Sequence[EpisodeResult], free: Sequence[EpisodeResult]) -> None:
    """Top (x-y) and side (x-z) views per policy, like Fig. 8: blue with obstacles, red without."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    config = task_config(task)
    goals = np.asarray(config["scene"]["goals"], dtype=float)
    policies = list(dict.fromkeys(r.policy for r in results))
    fig, axes = plt.subplots(2, len(policies), figsize=(4.2 * len(policies), 6.5), squeeze=False, constrained_layout=True)
    low, high = config["scene"]["arena"]["low"], config["scene"]["arena"]["high"]
    for col, name in enumerate(policies):
        top, side = axes[0, col], axes[1, col]
        mine = [r for r in results if r.policy == name]
        draw_obstacles(top, side, config, mine[0].obstacle_offsets)
        for k, r in enumerate(mine[:PLOTTED_EPISODES]):
            style = dict(color="tab:blue", lw=1.2 if k == 0 else 0.6, alpha=1.0 if k == 0 else 0.5)
            top.plot(r.trajectory[:, 0], r.trajectory[:, 1], **style)
            side.plot(r.trajectory[:, 0], r.trajectory[:, 2], **style)
            end = "x" if r.collision else ("o" if r.success else "s")
            top.plot(*r.trajectory[-1, :2], end, color="tab:blue", ms=5)
        for r in free:
            if r.policy == name:
                top.plot(r.trajectory[:, 0], r.trajectory[:, 1], color="tab:red", lw=1.0, ls="--")
                side.plot(r.trajectory[:, 0], r.trajectory[:, 2], color="tab:red", lw=1.0, ls="--")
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
    fig.suptitle(f"{task}: blue with obstacles (first {min(PLOTTED_EPISODES, len(results) // len(policies))} episodes; "
                 "x collision, o success), red dashed without; goals green", fontsize=10)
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
