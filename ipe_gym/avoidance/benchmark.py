"""Benchmark avoidance policies on the goal tasks (``ipe-gym benchmark``).

Episode k of every policy is reset with seed ``seed + k``, so all policies meet the same starts and
obstacle placements, and a result does not depend on how episodes were spread over workers.
Per task and policy the summary gives, with 95 % confidence intervals (Wilson for rates, Student t
for means):

- success rate (the last goal reached) and collision rate;
- minimum clearance: the smallest rotor-hub distance to any surface over the episode (m; the
  distances are the env's, capped at ``proximity.d_max``), mean over episodes;
- time to goal (s) and path length (m, of the centre of mass), over the successful episodes;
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

Files in ``<out>/<task>/``: ``episodes.csv`` (one row per episode; a procedural episode's
``layout`` id and ``split`` name its layout together, as an id names one layout per split), ``summary.csv``,
``summary.md``, ``summary.json``, ``trajectories.png`` (top and side views like Fig. 8: each
policy's first episodes with obstacles and their reruns without, every obstacle in its pose; a
procedural task draws episode 0 and its layout) and, asked for, ``episode.mp4`` or ``episode.gif``
(an ``rgb_array`` video of one episode: MP4 when imageio-ffmpeg is installed, :mod:`ipe_gym.video`),
and last ``run.json``, the settings they are of: a finished folder of other settings is refused.
Every file is written atomically.

This module spreads the episodes over workers and keeps finished ones across an interruption;
:mod:`ipe_gym.avoidance.episodes` flies one episode, :mod:`ipe_gym.avoidance.report` summarises,
tabulates and draws them.
"""

from __future__ import annotations

import hashlib
import io
import json
import shutil
import zipfile
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

import ipe_gym
from ipe_gym.atomic import write_bytes
from ipe_gym.avoidance.episodes import (
    EPISODE_ARRAYS,
    EPISODE_SCALARS,
    EpisodeResult,
    LayoutChoice,
    layout_choice,
    path_change,
    run_episode,
    task_config,
    task_env_info,
)
from ipe_gym.avoidance.policies import make_policy
from ipe_gym.avoidance.report import (  # noqa: F401  (wilson, draw_obstacles, ...: the benchmark's API)
    draw_obstacles,
    format_table,
    mean_interval,
    memorisation_score,
    plot_trajectories,
    summarize,
    wilson,
    write_files,
)
from ipe_gym.backends import default_workers, run_units
from ipe_gym.config import ConfigSource
from ipe_gym.envs import TASK_IDS
from ipe_gym.runs import OtherSettings, file_sha256, output_lock, read_json, settings_differ
from ipe_gym.video import resolve_video_format, write_video

_WORKER_CACHE: dict = {}


def _worker(job: tuple) -> EpisodeResult:
    task, spec, seed, episode, models, agents, obstacles, config, layouts = job
    return run_episode(
        task, spec, seed, episode, models, agents, obstacles, config=config, layouts=layouts, _cache=_WORKER_CACHE
    )[0]


def _init_worker() -> None:
    import torch

    torch.set_num_threads(1)  # one process per core already


REFERENCE = "pf-oracle"  # the policy whose path change the memorisation score compares with


def benchmark(
    task: str,
    policies: Sequence[str],
    episodes: int,
    out: str | Path,
    seed: int = 0,
    workers: int | None = None,
    models: str | Path | None = None,
    agents: str | Path | None = None,
    video: bool | str = False,
    config: ConfigSource = None,
    progress: bool = True,
    split: str | None = None,
    difficulty: int | None = None,
    overwrite: bool = False,
    check_only: bool = False,
) -> dict[str, dict[str, Any]]:
    """Run every policy for ``episodes`` episodes on ``task``; write the files of the module docstring.
    ``config`` (mapping or YAML path) overrides ``assets/avoidance.yaml`` (``repulsion.<surface>.r``, ...);
    ``split`` and ``difficulty`` choose a procedural task's layouts (default the test split at the
    scene's difficulty; an error for a fixed task). ``video`` True writes ``episode.mp4`` when
    imageio-ffmpeg is installed, else ``episode.gif``; ``"mp4"`` or ``"gif"`` asks for one. A task
    folder that holds a finished benchmark of other settings is refused unless ``overwrite``;
    ``check_only`` returns ({}) after that check, before anything flies."""
    if task not in TASK_IDS:
        raise ValueError(f"unknown task {task!r}; known: {', '.join(TASK_IDS)}")
    if episodes < 1:
        raise ValueError("episodes must be >= 1")
    layouts = layout_choice(task, split, difficulty)
    # checked before any episode flies: MP4 asked for without imageio-ffmpeg fails now, not at the end
    video_format = resolve_video_format(None if video is True else video) if video else None
    policies = list(dict.fromkeys(policies))
    flown = policies + ([REFERENCE] if REFERENCE not in policies else [])
    # build each policy once here, so a missing model or agent fails before any worker starts
    env_info = task_env_info(task)
    names = {
        spec: make_policy(spec, task, env_info, models=models, agents=agents, config=config).label for spec in flown
    }
    if len(set(names.values())) != len(names):
        names = {spec: spec for spec in flown}
    jobs = [
        (task, spec, seed, k, models, agents, obstacles, config, layouts)
        for obstacles in (True, False)
        for spec in flown
        for k in range(episodes)
    ]
    folder = Path(out) / task
    with output_lock(folder):
        env_config = task_config(task, layouts)
        identity = _identity(task, seed, flown, models, agents, config, layouts, env_config)
        finished = {**identity, "policies": policies, "episodes": episodes}
        if not overwrite:
            _check_finished(folder, finished)
        if check_only:
            return {}
        results = _run_jobs(folder, jobs, identity, workers, progress)
        for job, result in zip(jobs, results, strict=True):
            result.policy = names[job[1]]
        half = len(jobs) // 2
        with_obstacles, free = results[:half], results[half:]
        for r, rerun in zip(with_obstacles, free, strict=True):
            r.path_change = path_change(r.trajectory, rerun.trajectory)
        reference = mean_interval([r.path_change for r in with_obstacles if r.policy == names[REFERENCE]])[0]
        shown = [r for r in with_obstacles if r.policy in {names[spec] for spec in policies}]
        summaries = {
            names[spec]: summarize([r for r in shown if r.policy == names[spec]], reference) for spec in policies
        }
        realism = env_config["realism"]
        write_files(folder, task, shown, summaries, seed, layouts, realism)
        plot_trajectories(
            folder / "trajectories.png",
            task,
            shown,
            [r for r in free if r.policy in {names[spec] for spec in policies}],
            layouts,
        )
        if video_format:
            _, frames = run_episode(
                task, policies[0], seed, 0, models, agents, render=True, config=config, layouts=layouts
            )
            write_video(folder / f"episode.{video_format}", frames, fps=10)  # twice real time
        write_bytes(folder / RUN_FILE, json.dumps(finished, indent=1).encode())  # what the files above are of
        shutil.rmtree(_parts_folder(folder), ignore_errors=True)  # the files above now hold every episode
    print(format_table(task, summaries, layouts, realism))
    return summaries


# ---- finished episodes survive an interruption ---------------------------------------------------


def _parts_folder(folder: Path) -> Path:
    return folder / "episodes.parts"


RUN_FILE = "run.json"  # a finished benchmark's settings, beside its files


def _check_finished(folder: Path, finished: dict[str, Any]) -> None:
    """Refuse a task folder whose files are a finished benchmark of other settings (another
    --episodes, --seed, policy, models folder, ...), before an episode flies: flying again would
    replace them. A folder finished before the settings were recorded has no run.json and is
    replaced as before."""
    path = folder / RUN_FILE
    if not path.is_file():
        return
    stored = read_json(path, "benchmark settings")
    mine = json.loads(json.dumps(finished, default=str))
    if not isinstance(stored, dict):
        raise OtherSettings(f"{path} is not a benchmark's settings; use another --out")
    differs = settings_differ(stored, mine)
    if differs:
        raise OtherSettings(f"{folder} holds a finished benchmark of other settings ({differs}); use another --out")


# what the policies load from a models or agents folder: networks, estimators, their settings and
# baselines; not the datasets, reports and figures that training and evaluating write beside them
LOADED_SUFFIXES = (".pt", ".json", ".npz")
REPORT_FILES = ("report.json",)


def _folder_sha256(path: str | Path | None) -> str | None:
    """One hash of the files under a models or agents folder that the policies load (or of one file)."""
    if path is None:
        return None
    path = Path(path)
    if path.is_file():
        return file_sha256(path)
    digest = hashlib.sha256()
    loaded = (p for p in path.rglob("*") if p.suffix in LOADED_SUFFIXES and p.name not in REPORT_FILES)
    for file in sorted(p for p in loaded if p.is_file() and not p.name.startswith(".")):
        digest.update(f"{file.relative_to(path)}\0{file_sha256(file)}\n".encode())
    return digest.hexdigest()


def _identity(
    task: str,
    seed: int,
    policies: Sequence[str],
    models: str | Path | None,
    agents: str | Path | None,
    config: ConfigSource,
    layouts: LayoutChoice | None,
    env_config: dict[str, Any],
) -> dict[str, Any]:
    """What an episode's result depends on besides its policy and index: a resume reuses stored
    episodes only if all of it is unchanged (an agent named by ``ppo=PATH`` included)."""
    from ipe_gym.avoidance.potential_field import load_avoidance_config

    named = {spec: _folder_sha256(spec.partition("=")[2]) for spec in policies if "=" in spec}
    return json.loads(
        json.dumps(
            {
                "task": task,
                "layouts": None if layouts is None else asdict(layouts),
                "seed": seed,
                "models_sha256": _folder_sha256(models),
                "agents_sha256": _folder_sha256(agents),
                "named_agents_sha256": named,
                "config": load_avoidance_config(config),
                "package_version": ipe_gym.__version__,
                # the env's own config (vehicle, realism preset, scene): other physics, other episodes
                "env_config": env_config,
            },
            default=str,
        )
    )


def _episode_path(parts: Path, job: tuple) -> Path:
    _, spec, _, episode, _, _, obstacles, _, _ = job
    tag = hashlib.sha256(spec.encode()).hexdigest()[:12]  # a spec may hold a path: not a file name
    return parts / f"{tag}_{'obstacles' if obstacles else 'free'}_{episode:05d}.npz"


def _save_episode(path: Path, result: EpisodeResult) -> None:
    buffer = io.BytesIO()
    # values typed Any: numpy's stubs take a mapping of arrays for one that may name savez's allow_pickle
    arrays: dict[str, Any] = {k: getattr(result, k) for k in EPISODE_ARRAYS}
    arrays.update({k: np.asarray(getattr(result, k)) for k in EPISODE_SCALARS})
    np.savez(buffer, **arrays)
    write_bytes(path, buffer.getvalue())


def _load_episode(path: Path) -> EpisodeResult | None:
    try:
        with np.load(path, allow_pickle=False) as saved:
            values = {k: saved[k].item() for k in EPISODE_SCALARS}
            return EpisodeResult(**values, **{k: saved[k] for k in EPISODE_ARRAYS})
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None  # damaged: fly that episode again


def _run_jobs(
    folder: Path, jobs: list[tuple], identity: dict[str, Any], workers: int | None, progress: bool
) -> list[EpisodeResult]:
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
    bar = tqdm(
        total=len(jobs), initial=len(results), desc=f"benchmark {jobs[0][0]}", unit="episode", disable=not progress
    )

    def save(index: int, result: EpisodeResult) -> None:
        _save_episode(_episode_path(parts, jobs[index]), result)
        results[index] = result
        bar.update()

    workers = max(1, min(workers or default_workers(), len(pending) or 1))
    try:
        run_units(
            _worker,
            [jobs[index] for index in pending],
            workers,
            lambda position, result: save(pending[position], result),
            _init_worker,
        )
    finally:
        bar.close()
    return [results[index] for index in range(len(jobs))]
