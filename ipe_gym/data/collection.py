"""Collect labelled IPE flights into a Parquet file.

Each trial is one vehicle flying one trajectory for ``duration`` seconds from its own seed (children
of ``seed`` by ``numpy.random.SeedSequence``). Trials run as the vehicles of native vector envs,
spread over ``workers`` processes. A vehicle of a vector env produces exactly a single env's numbers,
so the file does not depend on the worker count. Every finished trial is written at once, atomically,
to ``<out>.parts/``, and a resumed run never recomputes it. The final file is assembled in trial order
and renamed into place, so an interrupted run never leaves a partial ``<out>``.

What an interruption loses: the trials in flight. A vector env's vehicles fly in lockstep, so a
worker's job of up to ``MAX_VEHICLES_PER_ENV`` trials is written at once, and a kill loses at most
``workers * MAX_VEHICLES_PER_ENV`` trials. One trial per env would lose at most ``workers``, but flies
a trial about 1.7x slower (IPECeiling-v0: 0.14 s per 20 s trial alone, 0.074 s in a vector env of 8).

Columns, one row per control step (20 Hz): ``trial``, ``step``, ``time`` (s); one column per
element of each sensing channel the env observes (by default the paper's signals,
:data:`ipe_gym.features.channels.ALL_CHANNELS`); the true ``d_ground``, ``d_ceiling``,
``d_wall`` (m, capped at d_max); ``x, y, z`` (m), ``vx, vy, vz`` (m/s), ``roll, pitch, yaw`` (rad);
``thrust_ratio_1..N`` (N rotors); ``wall_dir_x, wall_dir_y, wall_dir_z``, the unit vector
toward the nearest wall (world frame, zero for none); ``collision``; the step that produced the
row: ``action_1..K`` (float32, the velocity action sent, NaN on a trial's reset row), ``reward``
(the env's, 0 in the sensing envs) and ``terminated`` (the env ended the trial there); ``zone`` (0
where no zone is marked). The schema metadata key
``ipe_gym`` holds JSON with the env id, package version, the full config, the trajectory, the
seeds, the rotor radius, the env's ray cap ``d_max`` and ``trajectory_far_ratio``, the far end
(d/R) of the trajectory's distance range with its defaults filled in (null for free and route
flights): the accuracy scale of eq. (11), :func:`ipe_gym.learning.accuracy.accuracy_scale`.
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from tqdm import tqdm

from ipe_gym.atomic import atomic_path, check_writable, write_bytes
from ipe_gym.backends import default_workers, run_units
from ipe_gym.physics.surfaces import SURFACES
from ipe_gym.runs import CorruptFile, OtherSettings, describe_differences, output_lock, read_json, settings_differ

METADATA_KEY = b"ipe_gym"
# the surface a scene's distances refer to: each surface's own scene, and the simulation study's ceiling
SURFACE_OF_SCENE = {**{surface: surface for surface in SURFACES}, "ceiling_sim": "ceiling"}
MAX_VEHICLES_PER_ENV = 8


@dataclass(frozen=True)
class Dataset:
    columns: dict[str, np.ndarray]
    metadata: dict[str, Any]

    def __len__(self) -> int:
        return len(self.columns["trial"])


def trial_seeds(seed: int, trials: int) -> list[tuple[int, int]]:
    """(env seed, trajectory seed) of each trial."""
    states = [child.generate_state(2, dtype=np.uint32) for child in np.random.SeedSequence(seed).spawn(trials)]
    return [(int(state[0]), int(state[1])) for state in states]


def write_table(table: pa.Table, path: Path) -> None:
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)


class FlightRecorder:
    """The dataset columns of the n vehicles of an env, one row per control step (module docstring).

    ``env`` is the unwrapped env (single or vector): every sensing channel it observes is recorded,
    a user's too, with the channel's own columns, then the labels from ``info``, then the step's
    ``action_1..K``, ``reward`` and ``terminated`` (what an offline-RL export needs, e.g. Minari's).
    """

    def __init__(self, env: Any, rows: int):
        from ipe_gym.components import REGISTRY, ComponentConfig

        sim = env.simulator
        self.signals = {c.name: c.columns for c in env.channels if c.group == "sensing"}
        self.ratios = [f"thrust_ratio_{r + 1}" for r in range(sim.n_rotors)]
        # the true wall direction, a label like the distances: the oracle channel's one formula
        self.wall_label = REGISTRY.get("channel", "wall_direction")(ComponentConfig(), env.config, sim)
        n = sim.n
        self.records = {name: np.zeros((rows, n), np.float32) for names in self.signals.values() for name in names}
        floats = [
            "time",
            "d_ground",
            "d_ceiling",
            "d_wall",
            "x",
            "y",
            "z",
            "vx",
            "vy",
            "vz",
            "roll",
            "pitch",
            "yaw",
            *self.ratios,
            *self.wall_label.columns,
        ]
        self.records.update({name: np.zeros((rows, n)) for name in floats})
        self.records["collision"] = np.zeros((rows, n), bool)
        action_space = getattr(env, "single_action_space", None) or env.action_space
        self.actions = [f"action_{a + 1}" for a in range(action_space.shape[0])]
        # NaN: no action led to the row (the reset row, or a caller that does not pass it)
        self.records.update({name: np.full((rows, n), np.nan, np.float32) for name in self.actions})
        self.records["reward"] = np.zeros((rows, n))
        self.records["terminated"] = np.zeros((rows, n), bool)

    def record(
        self,
        k: int,
        obs: Mapping[str, np.ndarray],
        info: Mapping[str, Any],
        action: np.ndarray | None = None,
        reward: float | np.ndarray = 0.0,
        terminated: bool | np.ndarray = False,
    ) -> None:
        """Row k from a step's (batched, or a single env's) observation and info, and the action,
        reward and termination of the step that produced it (none for the reset row)."""
        records = self.records
        if action is not None:
            values = np.atleast_2d(action)
            for c, name in enumerate(self.actions):
                records[name][k] = values[:, c]
        records["reward"][k] = reward
        records["terminated"][k] = terminated
        for key, names in self.signals.items():
            values = np.atleast_2d(obs[key])
            for c, name in enumerate(names):
                records[name][k] = values[:, c]
        records["time"][k] = info["time"]
        for key in ("d_ground", "d_ceiling", "d_wall"):
            records[key][k] = info[key]
        for group, names in (
            ("position", "xyz"),
            ("velocity", ("vx", "vy", "vz")),
            ("attitude", ("roll", "pitch", "yaw")),
        ):
            values = np.atleast_2d(info[group])
            for c, name in enumerate(names):
                records[name][k] = values[:, c]
        ratio = np.atleast_2d(info["thrust_ratio"])
        for r, name in enumerate(self.ratios):
            records[name][k] = ratio[:, r]
        for name, value in zip(self.wall_label.columns, self.wall_label.read().T, strict=True):
            records[name][k] = value
        records["collision"][k] = info["collision"]

    def table(self, i: int, rows: int, trial: int, zones: np.ndarray | None = None) -> pa.Table:
        """Vehicle i's first ``rows`` rows as trial ``trial``."""
        columns = {"trial": np.full(rows, trial, np.int32), "step": np.arange(rows, dtype=np.int32)}
        columns.update({name: values[:rows, i] for name, values in self.records.items()})
        columns["zone"] = (np.zeros(rows) if zones is None else zones[:rows]).astype(np.int16)
        return pa.table(columns)


def _fly(job: Mapping[str, Any]) -> list[tuple[int, pa.Table]]:
    """Fly some trials together in one vector env (runs in a worker process)."""
    import gymnasium as gym

    import ipe_gym  # noqa: F401
    from ipe_gym.data.trajectories import Surface, make_trajectory
    from ipe_gym.envs.vector import IPEVectorEnv

    trials, seeds, n = job["trials"], job["seeds"], len(job["trials"])
    vec = gym.make_vec(
        job["env_id"],
        num_envs=n,
        vectorization_mode="vector_entry_point",
        scene=job["scene"],
        config=job["config"],
        max_episode_steps=None,
    )
    env = vec.unwrapped
    assert isinstance(env, IPEVectorEnv)  # an ipe-gym id in vector_entry_point mode
    sim = env.simulator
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
        options = {"reset_mask": mask, "position": tuple(paths[i, 0])}
        if job["yaws"]:
            options["yaw"] = math.radians(job["yaws"][trials[i] % len(job["yaws"])])
        # VectorEnv types the seed as one int; the native env takes one per vehicle
        obs, info = vec.reset(seed=[seeds[i][0] if m else None for m in mask], options=options)  # type: ignore[arg-type]
    recorder = FlightRecorder(env, steps + 1)
    recorder.record(0, obs, info)
    alive = np.ones(n, bool)
    length = np.full(n, steps + 1)
    for k in range(steps):
        actions = ((paths[:, k + 1] - paths[:, k]) / dt / max_speed).astype(np.float32)
        obs, reward, terminated, truncated, info = vec.step(actions)
        recorder.record(k + 1, obs, info, actions, reward, terminated)
        ended = alive & (terminated | truncated)
        length[ended] = k + 2  # the row of the step that ended it is kept
        alive &= ~ended
        if not alive.any():
            break
    vec.close()
    return [(trial, recorder.table(i, int(length[i]), trial, zones[i])) for i, trial in enumerate(trials)]


def _fingerprint(job_spec: Mapping[str, Any]) -> str:
    return hashlib.sha256(json.dumps(job_spec, sort_keys=True, default=str).encode()).hexdigest()


def collection_spec(
    env_id: str,
    trajectory: str = "sinusoid",
    trials: int = 20,
    duration: float = 300.0,
    seed: int = 0,
    config: Mapping[str, Any] | None = None,
    trajectory_params: Mapping[str, Any] | None = None,
    surface: str | None = None,
    scene: str | None = None,
    yaws: Sequence[float] | None = None,
) -> dict[str, Any]:
    """What :func:`collect` stores of a collection and compares on a resume, as stored (after a
    JSON round trip): the arguments checked, the scene and surface resolved, the full config."""
    import ipe_gym
    from ipe_gym.config import build_config

    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ValueError(f"trials must be a whole number >= 1, got {trials!r}")
    if not duration > 0:
        raise ValueError(f"duration must be > 0 s, got {duration!r}")
    yaws = [float(y) for y in (yaws or ())]
    if not all(math.isfinite(y) for y in yaws):
        raise ValueError(f"yaws must be finite angles in degrees, got {yaws}")
    if env_id not in ipe_gym.ENV_IDS:
        raise ValueError(f"unknown env id {env_id!r}; known: {', '.join(ipe_gym.ENV_IDS)}")
    # the env says which surface it is about, whatever scene it flies
    surface = surface or SURFACE_OF_SCENE.get(ipe_gym.ENV_IDS[env_id][1])
    scene = scene or ipe_gym.ENV_IDS[env_id][1]
    if surface is None:
        raise ValueError(f"{env_id} has several surfaces: say which one the trajectory follows (surface=...)")
    if Path(str(scene)).suffix in (".yaml", ".yml") and Path(str(scene)).is_file():
        scene = str(Path(scene).resolve())  # one scene file, however its path is spelled
    spec = {
        "env_id": env_id,
        "scene": str(scene),
        "config": build_config(scene, config),
        "trajectory": trajectory,
        "trajectory_params": dict(trajectory_params or {}),
        "surface": surface,
        "duration": float(duration),
        "seed": int(seed),
        "trials": trials,
        "package_version": ipe_gym.__version__,
    }
    if yaws:  # stored only when given, so the datasets of earlier versions still match their collection
        spec["yaws"] = yaws
    return json.loads(json.dumps(spec, default=str))


def collect(
    env_id: str,
    out: str | Path,
    trajectory: str = "sinusoid",
    trials: int = 20,
    duration: float = 300.0,
    seed: int = 0,
    workers: int | None = None,
    config: Mapping[str, Any] | None = None,
    trajectory_params: Mapping[str, Any] | None = None,
    surface: str | None = None,
    scene: str | None = None,
    progress: bool = True,
    overwrite: bool = False,
    yaws: Sequence[float] | None = None,
) -> Path:
    """Fly ``trials`` trials of ``trajectory`` in ``env_id`` and write them to ``out`` (Parquet).

    ``scene`` replaces the env's scene (a shipped name such as ``"ceiling_multi"`` or a YAML path).
    ``surface`` (ground, ceiling, wall) is the one the trajectory's distances refer to; by default
    the env's own. ``config`` overrides the env's config, ``trajectory_params`` the trajectory's
    parameters. ``workers`` defaults to every core.

    An existing ``out`` of the same collection is kept as it is; one of another collection is
    refused (naming the settings that differ) unless ``overwrite``. A second run writing the same
    ``out`` at once is refused (:class:`ipe_gym.runs.OutputBusy`).
    """
    import gymnasium as gym

    from ipe_gym.data.trajectories import Surface, far_ratio, make_trajectory
    from ipe_gym.envs.base import ipe_env

    spec = collection_spec(env_id, trajectory, trials, duration, seed, config, trajectory_params, surface, scene, yaws)
    scene, surface, workers, out = spec["scene"], spec["surface"], workers or default_workers(), Path(out)
    check_writable(out)  # a folder or an unwritable place is named now, not after the flights
    make_trajectory(trajectory, **spec["trajectory_params"])  # fail early on a bad name or parameter
    # the env and the surface before any file is written: a bad config, channel or surface fails now
    env = ipe_env(gym.make(env_id, scene=scene, config=config))
    try:
        sim = env.simulator
        Surface.from_config(env.config, surface, sim.rotor_radius, sim.scene.layout.rotor_positions)
        scales = {"rotor_radius": env.rotor_radius, "d_max": env.d_max, "control_frequency": env.control_frequency}
        if round(duration * env.control_frequency) < 1:  # a trial of no step: nothing to record
            raise ValueError(
                f"duration must be at least one control step ({1 / env.control_frequency:g} s), got {duration!r}"
            )
    finally:
        env.close()
    with output_lock(out):
        if out.exists() and finished_collection(out, spec, overwrite):
            return out  # this very collection is done: nothing to fly
        _fly_pending(out, spec, config, workers, overwrite, progress)
        parts = _parts_folder(out)
        seeds = trial_seeds(seed, trials)
        metadata = {
            **spec,
            "trial_seeds": seeds,
            "vehicle": spec["config"]["vehicle"],
            **scales,
            # resolved now: a later change of a trajectory's defaults must not move the scale
            "trajectory_far_ratio": far_ratio(trajectory, spec["trajectory_params"]),
        }
        table = pa.concat_tables([pq.read_table(_part_path(parts, t)) for t in range(trials)])
        table = table.replace_schema_metadata({METADATA_KEY: json.dumps(metadata, default=str).encode()})
        write_table(table, out)
        shutil.rmtree(parts)
    return out


def _parts_folder(out: Path) -> Path:
    return out.with_name(out.name + ".parts")


def _part_path(parts: Path, trial: int) -> Path:  # one finished trial, in ``<out>.parts/``
    return parts / f"trial_{trial:05d}.parquet"


def finished_collection(out: Path, spec: Mapping[str, Any], overwrite: bool) -> bool:
    """True if ``out`` is a finished dataset of ``spec``; raise if it is another one, unless ``overwrite``."""
    try:
        stored = read_dataset(out).metadata
    except (ValueError, OSError, pa.ArrowException) as exc:
        if overwrite:
            return False
        raise OtherSettings(f"{out} exists and is not an ipe-gym dataset ({exc}); use another --out") from None
    differs = settings_differ(stored, spec)
    if not differs:
        return True
    if overwrite:
        return False
    raise OtherSettings(f"{out} holds a finished dataset of a different collection ({differs}); use another --out")


def _fly_pending(
    out: Path, spec: Mapping[str, Any], config: Mapping[str, Any] | None, workers: int, overwrite: bool, progress: bool
) -> None:
    """Fly the trials that have no part file yet, writing each job's trials as it finishes."""
    out.parent.mkdir(parents=True, exist_ok=True)
    parts = _parts_folder(out)
    manifest = parts / "manifest.json"
    fingerprint = _fingerprint(spec)
    if parts.exists():
        stored = read_json(manifest, "collection manifest") if manifest.is_file() else {}
        if not isinstance(stored, dict):
            raise CorruptFile(
                f"collection manifest {manifest} is corrupt (not a JSON object); delete {parts} to start again"
            )
        if stored.get("fingerprint") != fingerprint:
            if not overwrite:
                theirs = stored.get("spec") or {}
                raise OtherSettings(
                    f"{parts} holds trials of a different collection ({describe_differences(theirs, spec)}); "
                    "delete it, repeat that collection's arguments, or use another --out"
                )
            shutil.rmtree(parts)
    if not parts.exists():
        parts.mkdir()
        write_bytes(manifest, json.dumps({"fingerprint": fingerprint, "spec": spec}, indent=1).encode())
    trials = spec["trials"]
    seeds = trial_seeds(spec["seed"], trials)
    pending = [t for t in range(trials) if not _part_path(parts, t).is_file()]
    chunk = max(1, min(MAX_VEHICLES_PER_ENV, math.ceil(len(pending) / workers))) if pending else 1
    jobs = [
        {
            **spec,
            "yaws": spec.get("yaws", []),
            "config": config or {},
            "trials": pending[i : i + chunk],
            "seeds": [seeds[t] for t in pending[i : i + chunk]],
        }
        for i in range(0, len(pending), chunk)
    ]
    bar = tqdm(
        total=trials,
        initial=trials - len(pending),
        desc=f"collecting {spec['env_id']}",
        unit="trial",
        disable=not progress,
    )

    def save(result: list[tuple[int, pa.Table]]) -> None:
        for trial, table in result:
            write_table(table, _part_path(parts, trial))
        bar.update(len(result))

    try:
        run_units(_fly, jobs, workers, lambda _, result: save(result))
    finally:
        bar.close()


def read_dataset(path: str | Path) -> Dataset:
    """Columns (as NumPy arrays) and metadata of a dataset written by :func:`collect`."""
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"dataset {path} is a folder; give the Parquet file 'ipe-gym collect' wrote")
    if not path.is_file():
        raise FileNotFoundError(f"dataset {path} does not exist")
    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError) as exc:  # truncated, or no Parquet at all
        raise ValueError(f"{path} is not an ipe-gym dataset: it cannot be read as Parquet ({exc})") from None
    raw = (table.schema.metadata or {}).get(METADATA_KEY)
    if raw is None:
        raise ValueError(f"{path} is not an ipe-gym dataset (no '{METADATA_KEY.decode()}' metadata)")
    try:
        metadata = json.loads(raw)
    except ValueError as exc:
        raise ValueError(f"{path} is not an ipe-gym dataset: its metadata are corrupt ({exc})") from None
    if not isinstance(metadata, dict):
        raise ValueError(f"{path} is not an ipe-gym dataset: its metadata are not a JSON object")
    return Dataset({name: table.column(name).to_numpy() for name in table.column_names}, metadata)
