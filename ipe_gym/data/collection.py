"""Collect labelled IPE flights into a Parquet file.

Each trial is one vehicle flying one trajectory for ``duration`` seconds from its own seed (children
of ``seed`` by ``numpy.random.SeedSequence``). Trials run as the vehicles of native vector envs,
spread over ``workers`` processes. A vehicle of a vector env produces exactly a single env's numbers,
so the file does not depend on the worker count. Every finished trial is written at once, atomically,
to ``<out>.parts/``, and a resumed run never recomputes it. The final file is assembled in trial order
and renamed into place, so an interrupted run never leaves a partial ``<out>``.

Columns, one row per control step (20 Hz): ``trial``, ``step``, ``time`` (s); the observation
channels of :data:`ipe_gym.features.channels.ALL_CHANNELS`; the true ``d_ground``, ``d_ceiling``,
``d_wall`` (m, capped at d_max); ``x, y, z`` (m), ``vx, vy, vz`` (m/s), ``roll, pitch, yaw`` (rad);
``thrust_ratio_1..4``; ``collision``; ``zone`` (0 where no zone is marked). The schema metadata key
``ipe_gym`` holds JSON with the env id, package version, the full config, the trajectory, the
seeds and the rotor radius.
"""

from __future__ import annotations

import concurrent.futures
import hashlib
import json
import math
import multiprocessing
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from tqdm import tqdm

from ipe_gym.atomic import atomic_path
from ipe_gym.features.channels import CHANNELS

METADATA_KEY = b"ipe_gym"
SURFACE_OF_SCENE = {"ground": "ground", "ceiling": "ceiling", "ceiling_sim": "ceiling", "wall": "wall"}
MAX_VEHICLES_PER_ENV = 8


@dataclass(frozen=True)
class Dataset:
    columns: dict[str, np.ndarray]
    metadata: dict[str, Any]

    def __len__(self) -> int:
        return len(self.columns["trial"])


def trial_seeds(seed: int, trials: int) -> list[tuple[int, int]]:
    """(env seed, trajectory seed) of each trial."""
    children = np.random.SeedSequence(seed).spawn(trials)
    return [tuple(int(v) for v in child.generate_state(2, dtype=np.uint32)) for child in children]


def _write_atomic(table: pa.Table, path: Path) -> None:
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)


def _fly(job: Mapping[str, Any]) -> list[tuple[int, pa.Table]]:
    """Fly some trials together in one vector env (runs in a worker process)."""
    import gymnasium as gym

    import ipe_gym  # noqa: F401
    from ipe_gym.data.trajectories import Surface, make_trajectory

    trials, seeds, n = job["trials"], job["seeds"], len(job["trials"])
    vec = gym.make_vec(job["env_id"], num_envs=n, vectorization_mode="vector_entry_point",
                       scene=job["scene"], config=job["config"], max_episode_steps=None)
    env, sim = vec.unwrapped, vec.unwrapped.simulator
    dt, max_speed = sim.control_dt, env.settings.max_speed
    surface = Surface.from_config(env.config, job["surface"], sim.rotor_radius, sim.scene.layout.rotor_positions)
    steps = int(round(job["duration"] / dt))
    trajectory = make_trajectory(job["trajectory"], **job["trajectory_params"])
    flights = [trajectory(surface, np.random.default_rng(traj_seed), steps, dt) for _, traj_seed in seeds]
    paths, zones = np.array([p for p, _ in flights]), np.array([z for _, z in flights])
    speed = np.abs(np.diff(paths, axis=1)).max() / dt if steps else 0.0
    if speed > max_speed * (1 + 1e-9):
        raise ValueError(f"the trajectory needs {speed:.3f} m/s per axis, above env.max_speed = {max_speed} m/s")
    for i in range(n):
        mask = np.arange(n) == i
        obs, info = vec.reset(seed=[seeds[i][0] if m else None for m in mask],
                              options={"reset_mask": mask, "position": tuple(paths[i, 0])})
    records = {name: np.zeros((steps + 1, n), np.float32) for names in CHANNELS.values() for name in names}
    float_cols = ["time", "d_ground", "d_ceiling", "d_wall", "x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw",
                  "thrust_ratio_1", "thrust_ratio_2", "thrust_ratio_3", "thrust_ratio_4"]
    records.update({name: np.zeros((steps + 1, n)) for name in float_cols})
    records["collision"] = np.zeros((steps + 1, n), bool)
    length = np.full(n, steps + 1)

    def record(k: int, obs: Mapping[str, np.ndarray], info: Mapping[str, np.ndarray]) -> None:
        for key, names in CHANNELS.items():
            for c, name in enumerate(names):
                records[name][k] = obs[key][:, c]
        records["time"][k] = info["time"]
        for key in ("d_ground", "d_ceiling", "d_wall"):
            records[key][k] = info[key]
        for c, name in enumerate(("x", "y", "z")):
            records[name][k] = info["position"][:, c]
        for c, name in enumerate(("vx", "vy", "vz")):
            records[name][k] = info["velocity"][:, c]
        for c, name in enumerate(("roll", "pitch", "yaw")):
            records[name][k] = info["attitude"][:, c]
        for r in range(4):
            records[f"thrust_ratio_{r + 1}"][k] = info["thrust_ratio"][:, r]
        records["collision"][k] = info["collision"]

    record(0, obs, info)
    alive = np.ones(n, bool)
    for k in range(steps):
        actions = ((paths[:, k + 1] - paths[:, k]) / dt / max_speed).astype(np.float32)
        obs, _, terminated, truncated, info = vec.step(actions)
        record(k + 1, obs, info)
        ended = alive & (terminated | truncated)
        length[ended] = k + 2  # the row of the step that ended it is kept
        alive &= ~ended
        if not alive.any():
            break
    vec.close()
    out = []
    for i, trial in enumerate(trials):
        m = int(length[i])
        columns = {"trial": np.full(m, trial, np.int32), "step": np.arange(m, dtype=np.int32)}
        columns.update({name: values[:m, i] for name, values in records.items()})
        columns["zone"] = zones[i, :m].astype(np.int16)
        out.append((trial, pa.table(columns)))
    return out


def _fingerprint(job_spec: Mapping[str, Any]) -> str:
    return hashlib.sha256(json.dumps(job_spec, sort_keys=True, default=str).encode()).hexdigest()


def collect(env_id: str, out: str | Path, trajectory: str = "sinusoid", trials: int = 20, duration: float = 300.0,
            seed: int = 0, workers: int | None = None, config: Mapping[str, Any] | None = None,
            trajectory_params: Mapping[str, Any] | None = None, surface: str | None = None,
            scene: str | None = None, progress: bool = True) -> Path:
    """Fly ``trials`` trials of ``trajectory`` in ``env_id`` and write them to ``out`` (Parquet).

    ``scene`` replaces the env's scene (a shipped name such as ``"ceiling_multi"`` or a YAML path).
    ``surface`` (ground, ceiling, wall) is the one the trajectory's distances refer to; by default
    the env's own. ``config`` overrides the env's config, ``trajectory_params`` the trajectory's
    parameters. ``workers`` defaults to every core.
    """
    import gymnasium as gym

    import ipe_gym
    from ipe_gym.config import build_config

    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ValueError(f"trials must be a whole number >= 1, got {trials!r}")
    if not duration > 0:
        raise ValueError(f"duration must be > 0 s, got {duration!r}")
    if env_id not in ipe_gym.ENV_IDS:
        raise ValueError(f"unknown env id {env_id!r}; known: {', '.join(ipe_gym.ENV_IDS)}")
    # the env says which surface it is about, whatever scene it flies
    surface = surface or SURFACE_OF_SCENE.get(ipe_gym.ENV_IDS[env_id][1])
    scene = scene or ipe_gym.ENV_IDS[env_id][1]
    if surface is None:
        raise ValueError(f"{env_id} has several surfaces: say which one the trajectory follows (surface=...)")
    workers = workers or os.cpu_count() or 1
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    full_config = build_config(scene, config)
    spec = {"env_id": env_id, "scene": str(scene), "config": full_config, "trajectory": trajectory,
            "trajectory_params": dict(trajectory_params or {}), "surface": surface, "duration": float(duration),
            "seed": int(seed), "trials": trials, "package_version": ipe_gym.__version__}
    from ipe_gym.data.trajectories import make_trajectory

    make_trajectory(trajectory, **spec["trajectory_params"])  # fail early on a bad name or parameter
    parts = out.with_name(out.name + ".parts")
    manifest = parts / "manifest.json"
    fingerprint = _fingerprint(spec)
    if parts.exists():
        if not manifest.is_file() or json.loads(manifest.read_text()).get("fingerprint") != fingerprint:
            raise ValueError(f"{parts} holds trials of a different collection; delete it or repeat that collection's arguments")
    else:
        parts.mkdir()
        manifest.write_text(json.dumps({"fingerprint": fingerprint}))
    seeds = trial_seeds(seed, trials)
    part_path = lambda t: parts / f"trial_{t:05d}.parquet"  # noqa: E731
    pending = [t for t in range(trials) if not part_path(t).is_file()]
    chunk = max(1, min(MAX_VEHICLES_PER_ENV, math.ceil(len(pending) / workers))) if pending else 1
    jobs = [{**spec, "config": config or {}, "trials": pending[i : i + chunk],
             "seeds": [seeds[t] for t in pending[i : i + chunk]]} for i in range(0, len(pending), chunk)]
    bar = tqdm(total=trials, initial=trials - len(pending), desc=f"collecting {env_id}", unit="trial", disable=not progress)
    try:
        if workers == 1 or len(jobs) <= 1:
            results = map(_fly, jobs)
            for result in results:
                for trial, table in result:
                    _write_atomic(table, part_path(trial))
                bar.update(len(result))
        else:
            # fork where there is one: workers then start without re-importing the caller's script
            # (spawn runs an unguarded script again in every worker)
            method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
            context = multiprocessing.get_context(method)
            with concurrent.futures.ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
                for future in concurrent.futures.as_completed([pool.submit(_fly, job) for job in jobs]):
                    result = future.result()
                    for trial, table in result:
                        _write_atomic(table, part_path(trial))
                    bar.update(len(result))
    finally:
        bar.close()

    env = gym.make(env_id, scene=scene, config=config).unwrapped
    metadata = {**spec, "trial_seeds": seeds, "vehicle": full_config["vehicle"], "rotor_radius": env.rotor_radius,
                "d_max": env.d_max, "control_frequency": env.control_frequency}
    env.close()
    table = pa.concat_tables([pq.read_table(part_path(t)) for t in range(trials)])
    table = table.replace_schema_metadata({METADATA_KEY: json.dumps(metadata, default=str).encode()})
    _write_atomic(table, out)
    shutil.rmtree(parts)
    return out


def read_dataset(path: str | Path) -> Dataset:
    """Columns (as NumPy arrays) and metadata of a dataset written by :func:`collect`."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"dataset {path} does not exist")
    table = pq.read_table(path)
    raw = (table.schema.metadata or {}).get(METADATA_KEY)
    if raw is None:
        raise ValueError(f"{path} is not an ipe-gym dataset (no '{METADATA_KEY.decode()}' metadata)")
    return Dataset({name: table.column(name).to_numpy() for name in table.column_names}, json.loads(raw))
