"""Export an ipe-gym dataset (the Parquet of :func:`ipe_gym.data.collection.collect` or of
``ipe-gym collect --pilot``) as a `Minari <https://minari.farama.org>`_ dataset, for offline RL.

Minari is the ``minari`` extra (``pip install "ipe-gym[minari]"``), imported only here.

One trial of the Parquet is one Minari episode, in file order (episode k is trial k of a
collection). A trial of T + 1 rows (its reset row, then one row per step) is an episode of T steps:

- ``observations``: a Dict of the recorded sensing channels (``motor``, ``motor_pairs``, ``acc``,
  ``gyro``, ``att_err`` by default), each the env's own float32 Box, T + 1 values per episode. For
  a sensing env (IPEGround/IPECeiling/IPEWall/IPECeilingSim) this is the env's observation space.
  A goal task's env also observes ``goal_delta``, ``velocity`` and ``attitude``, which a dataset
  does not record: the export's space is then the recorded subset.
- ``actions``: the recorded ``action_1..K`` of the steps (the env's velocity action Box(-1, 1, (3,))).
- ``rewards``: the env's reward of each step, as recorded: 0 in the sensing envs (they have no task),
  the sum of the task's terms in a goal task.
- ``terminations``: the env ended the episode at that step (a collision with
  ``terminate_on_collision``, leaving the arena, reaching the last goal); ``truncations``: the last
  step of an episode that was not terminated (the collection's ``duration``, or the env's time limit).
- ``infos`` (T + 1 values, the env's info keys where there is one): ``d_ground``, ``d_ceiling``,
  ``d_wall`` (the true distances, m), ``position``, ``velocity``, ``attitude``, ``thrust_ratio``,
  ``wall_direction``, ``collision``, ``time``, ``zone``, ``step``, and any other column under its own
  name: every column of the Parquet lands in the Minari dataset.

The env spec is the dataset's env id with the dataset's scene and full config as kwargs (and a
procedural task's layout split and difficulty), and the collection's episode length as
``max_episode_steps``, so ``dataset.recover_environment()`` builds the env that flew it. Each
episode's ``seed`` is the seed its env was reset with. The dataset's metadata hold the Parquet's
provenance under ``ipe_gym``, and require ``ipe-gym==<the version that collected it>``.

Where it is stored: ``root`` (``--root``), else ``$MINARI_DATASETS_PATH``, else Minari's default
``~/.minari/datasets``; ``minari.load_dataset(id)`` reads the same place, so with another root set
``MINARI_DATASETS_PATH`` to it before loading. The dataset is written beside its place in a hidden
folder and renamed into place, so an interruption never leaves a half-written dataset.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import re
import shutil
import tempfile
import warnings
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ipe_gym.data.collection import Dataset, read_dataset
from ipe_gym.runs import output_lock

INSTALL_HINT = 'pip install "ipe-gym[minari]"'
# Minari's storage format: arrow needs only pyarrow, which ipe-gym depends on anyway (hdf5 needs h5py)
DATA_FORMAT = "arrow"
STEP_COLUMNS = ("reward", "terminated")  # with the action columns: what each step adds to its row
# the env's info vectors and the Parquet columns of their elements
INFO_VECTORS = {
    "position": ("x", "y", "z"),
    "velocity": ("vx", "vy", "vz"),
    "attitude": ("roll", "pitch", "yaw"),
    "wall_direction": ("wall_dir_x", "wall_dir_y", "wall_dir_z"),
}
THRUST_RATIO_PREFIX = "thrust_ratio_"


def _import_minari() -> Any:
    try:
        import minari
    except ImportError:
        raise ValueError(f"the Minari export needs Minari: {INSTALL_HINT}") from None
    return minari


def minari_root(root: str | Path | None = None) -> Path:
    """Where Minari datasets are stored: ``root``, else ``$MINARI_DATASETS_PATH``, else Minari's
    default ``~/.minari/datasets``."""
    if root is not None and str(root) != "":
        return Path(root).expanduser().resolve()
    configured = os.environ.get("MINARI_DATASETS_PATH")
    return Path(configured).expanduser().resolve() if configured else Path.home() / ".minari" / "datasets"


def check_dataset_id(dataset_id: str) -> str:
    """``dataset_id`` if Minari accepts it and it has a version; a ValueError saying the form otherwise."""
    _import_minari()
    from minari.dataset.minari_dataset import parse_dataset_id

    try:
        parse_dataset_id(dataset_id)
        versioned = re.search(r"-v\d+$", dataset_id) is not None  # Minari's own form leaves the version optional
    except (ValueError, TypeError):  # TypeError: Minari 0.5 fails on int(None) for an id without a version
        versioned = False
    if not versioned:
        raise ValueError(
            f"bad Minari dataset id {dataset_id!r}: the form is [namespace/]name-vN, of letters, digits, "
            "'-' and '_', e.g. ipe/ceiling-sinusoid-v0"
        )
    return dataset_id


def default_dataset_id(metadata: Mapping[str, Any]) -> str:
    """``ipe/<env>-<trajectory>-v0`` of a dataset: ``IPECeiling-v0`` flown along a sinusoid is
    ``ipe/ceiling-sinusoid-v0``, a ``--pilot pf-oracle`` collection ``ipe/procedural-guided-pf-oracle-v0``."""
    env_id, trajectory = metadata.get("env_id"), metadata.get("trajectory")
    if not isinstance(env_id, str) or not isinstance(trajectory, str):
        raise ValueError("the dataset's metadata name no env id and trajectory: pass --dataset-id")
    name = re.sub(r"-v\d+$", "", env_id).removeprefix("IPE")
    env = re.sub(r"(?<=[a-z0-9])(?=[A-Z])", "-", name).lower()
    return f"ipe/{env}-{re.sub(r'[^-_0-9A-Za-z]+', '-', trajectory).strip('-')}-v0"


def minari_env_spec(metadata: Mapping[str, Any]) -> Any:
    """The Gymnasium ``EnvSpec`` that rebuilds a dataset's env: its id, scene, full config, a
    procedural task's layout choice, and the collection's episode length (module docstring)."""
    import gymnasium as gym

    import ipe_gym

    env_id, config = metadata.get("env_id"), metadata.get("config")
    if env_id not in ipe_gym.ENV_IDS:
        raise ValueError(f"the dataset's env id {env_id!r} is not an ipe-gym env ({', '.join(ipe_gym.ENV_IDS)})")
    if not isinstance(config, Mapping):
        raise ValueError("the dataset's metadata hold no config (not a dataset written by ipe-gym collect)")
    base = gym.spec(env_id)
    kwargs = dict(base.kwargs)
    scene = metadata.get("scene")
    if isinstance(scene, str) and Path(scene).suffix in (".yaml", ".yml"):
        # a scene file by path: its contents, so the dataset does not depend on the file staying there
        kwargs["scene"] = {**config["scene"], "vehicle": config["vehicle"]}
    elif isinstance(scene, str):
        kwargs["scene"] = scene
    kwargs["config"] = dict(config)
    layouts = metadata.get("layouts") or {}
    if layouts.get("split") is not None:
        kwargs["layout_split"] = layouts["split"]
    if layouts.get("difficulty") is not None:
        kwargs["difficulty"] = layouts["difficulty"]
    steps = base.max_episode_steps
    if "duration" in metadata and "control_frequency" in metadata:  # a trajectory collection: its own length
        steps = int(round(float(metadata["duration"]) * float(metadata["control_frequency"])))
    return dataclasses.replace(base, kwargs=kwargs, max_episode_steps=steps)


@dataclasses.dataclass(frozen=True)
class MinariLayout:
    """Which Parquet columns make each part of a Minari episode."""

    observations: dict[str, tuple[str, ...]]  # observation key -> its channel's columns
    actions: tuple[str, ...]
    infos: dict[str, tuple[str, ...]]  # info key -> columns; a scalar info has one column of its own name


def minari_layout(env: Any, column_names: Sequence[str]) -> MinariLayout:
    """The layout of a dataset's columns for ``env`` (the unwrapped env the dataset's metadata build).

    A ValueError names the columns an export needs and the dataset lacks."""
    observations = {c.name: tuple(c.columns) for c in env.channels if c.group == "sensing"}
    actions = tuple(f"action_{a + 1}" for a in range(env.action_space.shape[0]))
    needed = [name for names in observations.values() for name in names]
    missing = [name for name in needed if name not in column_names]
    if missing:
        raise ValueError(f"it lacks the observation columns {', '.join(missing)} of the env's channels")
    missing = [name for name in (*actions, *STEP_COLUMNS) if name not in column_names]
    if missing:
        raise ValueError(
            f"it lacks the columns {', '.join(missing)}: it was collected by an ipe-gym that did not "
            "record each step's action, reward and termination; delete it and collect it again"
        )
    infos: dict[str, tuple[str, ...]] = {}
    used = {"trial", *needed, *actions, *STEP_COLUMNS}
    ratios = tuple(name for name in column_names if name.startswith(THRUST_RATIO_PREFIX))
    vectors = {**INFO_VECTORS, "thrust_ratio": ratios}
    for name in column_names:
        if name in used:
            continue
        vector = next((key for key, names in vectors.items() if name in names), None)
        if vector is None:
            infos[name] = (name,)
        elif vector not in infos and all(part in column_names for part in vectors[vector]):
            infos[vector] = vectors[vector]
        elif vector not in infos:  # a vector with elements missing: each element as it is
            infos[name] = (name,)
    return MinariLayout(observations, actions, infos)


def _trial_rows(trials: np.ndarray) -> list[np.ndarray]:
    """The rows of each trial, in file order; a ValueError if a trial's rows are not together."""
    starts = np.flatnonzero(np.r_[True, trials[1:] != trials[:-1]])
    bounds = np.r_[starts, len(trials)]
    if len(np.unique(trials[starts])) != len(starts):
        raise ValueError("its trials' rows are not contiguous (a trial appears in several runs of rows)")
    return [np.arange(bounds[k], bounds[k + 1]) for k in range(len(starts))]


def _episode_seeds(metadata: Mapping[str, Any], episodes: int) -> list[int | None]:
    """The seed each trial's env was reset with: a collection's trial seeds, a guided one's seed + k."""
    seeds = metadata.get("trial_seeds")
    if isinstance(seeds, list) and len(seeds) == episodes:
        return [int(pair[0]) for pair in seeds]
    if str(metadata.get("trajectory", "")).startswith("guided:") and isinstance(metadata.get("seed"), int):
        return [metadata["seed"] + k for k in range(episodes)]
    return [None] * episodes


def episode_buffers(data: Dataset, layout: MinariLayout, observation_dtypes: Mapping[str, Any]) -> list[Any]:
    """Minari ``EpisodeBuffer`` objects of the dataset's trials (module docstring)."""
    from minari.data_collector.episode_buffer import EpisodeBuffer

    columns = data.columns
    rows_of = _trial_rows(np.asarray(columns["trial"]))
    seeds = _episode_seeds(data.metadata, len(rows_of))
    buffers = []
    for episode, (rows, seed) in enumerate(zip(rows_of, seeds, strict=True)):
        trial = int(columns["trial"][rows[0]])
        if len(rows) < 2:
            raise ValueError(f"trial {trial} has only its reset row: a Minari episode needs at least one step")
        steps = rows[1:]
        actions = np.stack([columns[name][steps] for name in layout.actions], axis=1)
        if not np.isfinite(actions).all():
            raise ValueError(f"trial {trial} has steps without a recorded action (NaN in {', '.join(layout.actions)})")
        terminations = np.asarray(columns["terminated"][steps], dtype=bool)
        truncations = np.zeros(len(steps), dtype=bool)
        truncations[-1] = not terminations[-1]  # the collection, or the env's time limit, ended it there
        observations = {
            key: np.stack([columns[name][rows] for name in names], axis=1).astype(observation_dtypes[key])
            for key, names in layout.observations.items()
        }
        infos: dict[str, Any] = {}
        for key, names in layout.infos.items():
            if len(names) == 1 and names[0] == key:
                # a list of NumPy scalars: Minari 0.5's arrow storage writes a 1-D array info with an empty
                # shape tag that it cannot read back, while a list keeps the dtype and the shape (T + 1,)
                infos[key] = list(np.asarray(columns[key][rows]))
            else:
                infos[key] = np.stack([columns[name][rows] for name in names], axis=1)
        buffers.append(
            EpisodeBuffer(
                id=episode,
                seed=seed,
                observations=observations,
                actions=actions,
                rewards=np.asarray(columns["reward"][steps], dtype=np.float64),
                terminations=terminations,
                truncations=truncations,
                infos=infos,
            )
        )
    return buffers


@contextlib.contextmanager
def _datasets_path(root: Path) -> Iterator[None]:
    """Minari's root for the block: Minari reads ``MINARI_DATASETS_PATH`` at each call."""
    previous = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        yield
    finally:
        if previous is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous


def _description(metadata: Mapping[str, Any], episodes: int) -> str:
    trajectory = str(metadata.get("trajectory"))
    flown = (
        f"flown by the {trajectory.removeprefix('guided:')} policy"
        if trajectory.startswith("guided:")
        else f"along the {trajectory} trajectory for {metadata.get('duration')} s each"
    )
    return (
        f"ipe-gym {metadata.get('env_id')}: {episodes} episodes of the {metadata.get('vehicle')} quadrotor {flown} "
        f"(seed {metadata.get('seed')}). Observations: the recorded sensing channels; actions: the env's velocity "
        "action; rewards: the env's (0 in the sensing envs); infos: the true distances d_ground, d_ceiling, d_wall "
        "(m) and the other labels of the Parquet dataset. Provenance under the metadata key 'ipe_gym'."
    )


def check_new_dataset(dataset_id: str, root: str | Path | None = None, overwrite: bool = False) -> Path:
    """The folder the Minari dataset ``dataset_id`` takes under ``root`` (see :func:`minari_root`);
    a ValueError for a bad id, or for one that exists unless ``overwrite``; NotADirectoryError for a
    root that is a file."""
    base = minari_root(root)
    if base.exists() and not base.is_dir():  # found before anything flies, not at the export
        raise NotADirectoryError(f"the Minari root {base} is a file; give a folder")
    target = base / check_dataset_id(dataset_id)
    if target.exists() and not overwrite:
        raise ValueError(
            f"the Minari dataset {dataset_id} exists ({target}); pass --overwrite to replace it, or "
            "choose another --dataset-id"
        )
    return target


def staging_parquet(dataset_id: str, root: str | Path | None = None) -> Path:
    """Where ``ipe-gym collect --format minari`` without ``--out`` flies its Parquet: a hidden folder of
    the Minari root (Minari lists past it), at a fixed place so an interrupted collection resumes."""
    return minari_root(root) / ".ipe-gym-collect" / f"{check_dataset_id(dataset_id)}.parquet"


def remove_staging_parquet(path: Path, root: str | Path | None = None) -> None:
    """Delete a :func:`staging_parquet` once exported, and the folders it leaves empty."""
    path.unlink(missing_ok=True)
    top = minari_root(root) / ".ipe-gym-collect"
    folder = path.parent
    while folder != top.parent and folder.is_relative_to(top):
        try:
            folder.rmdir()
        except OSError:  # not empty: another collection's files
            return
        folder = folder.parent


@dataclasses.dataclass(frozen=True)
class MinariCollection:
    """A collection exported as a Minari dataset once flown (``ipe-gym collect --format minari``)."""

    dataset_id: str
    root: str | None  # the Minari root given, None for minari_root()'s default
    parquet: Path  # where the flights are written first: the --out given, else a staging_parquet
    staged: bool  # the Parquet is the staging file, deleted once exported


def minari_collection(
    output_format: str,
    env_id: str,
    trajectory: str,
    out: str | None = None,
    dataset_id: str | None = None,
    root: str | None = None,
    overwrite: bool = False,
) -> MinariCollection | None:
    """The Minari side of ``ipe-gym collect --format``. For ``output_format`` ``"minari"``: the dataset
    ``dataset_id`` (default: :func:`default_dataset_id` of ``env_id`` and ``trajectory``) under
    ``root`` that the flights are exported to, checked before anything flies
    (:func:`check_new_dataset`); they are written to ``out`` first, else to a :func:`staging_parquet`.
    For ``"parquet"``: None, and a ValueError if ``dataset_id`` or ``root`` is given."""
    if output_format != "minari":
        given = [flag for flag, value in (("--dataset-id", dataset_id), ("--minari-root", root)) if value]
        if given:
            raise ValueError(
                f"{' and '.join(given)} {'apply' if len(given) > 1 else 'applies'} only with --format minari"
            )
        return None
    dataset_id = dataset_id or default_dataset_id({"env_id": env_id, "trajectory": trajectory})
    root = root or None
    check_new_dataset(dataset_id, root, overwrite)
    staging = staging_parquet(dataset_id, root)
    return MinariCollection(dataset_id, root, Path(out) if out else staging, staged=not out)


def export_collection(collection: MinariCollection, data: Path, overwrite: bool = False) -> Path:
    """Export the flown Parquet ``data`` of ``collection`` (:func:`export_minari`), delete it if it was
    only staged, and return the Minari dataset's folder."""
    folder = export_minari(data, collection.dataset_id, root=collection.root, overwrite=overwrite)
    if collection.staged:
        remove_staging_parquet(collection.parquet, collection.root)
    return folder


def export_minari(
    data: str | Path,
    dataset_id: str | None = None,
    root: str | Path | None = None,
    overwrite: bool = False,
    author: str | None = None,
    author_email: str | None = None,
    code_permalink: str | None = None,
) -> Path:
    """Write the ipe-gym dataset ``data`` (Parquet) as the Minari dataset ``dataset_id`` and return its folder.

    ``dataset_id`` defaults to :func:`default_dataset_id`; ``root`` to :func:`minari_root`'s. An
    existing dataset of that id is refused unless ``overwrite``. A file that is not an ipe-gym
    dataset, a bad id or a dataset without the recorded steps raise ValueError (FileNotFoundError for
    a missing file), before anything is written.
    """
    import gymnasium as gym

    minari = _import_minari()
    path = Path(data)
    dataset = read_dataset(path)
    if dataset.metadata.get("env_id") is None:  # e.g. 'ipe-gym import crazyflie': no env stepped
        raise ValueError(
            f"{path} cannot be exported: it was flown by no env (source: "
            f"{dataset.metadata.get('source', 'unknown')}), so it has no actions, rewards or env to "
            "recover, which a Minari dataset needs"
        )
    dataset_id = check_dataset_id(dataset_id or default_dataset_id(dataset.metadata))
    root = minari_root(root)
    check_new_dataset(dataset_id, root, overwrite)  # early, before the episodes are built; again under the lock
    try:
        spec = minari_env_spec(dataset.metadata)
    except ValueError as exc:
        raise ValueError(f"{path} cannot be exported: {exc}") from None
    env = gym.make(spec)
    try:
        base = env.unwrapped
        env_observations = base.observation_space
        assert isinstance(env_observations, gym.spaces.Dict)  # every ipe-gym env observes a Dict
        try:
            layout = minari_layout(base, list(dataset.columns))
            observation_space = gym.spaces.Dict({key: env_observations[key] for key in layout.observations})
            buffers = episode_buffers(dataset, layout, {k: s.dtype for k, s in observation_space.items()})
        except ValueError as exc:
            raise ValueError(f"{path} cannot be exported: {exc}") from None
        # every check passed: only now is anything written
        target = root / dataset_id
        root.mkdir(parents=True, exist_ok=True)
        with output_lock(target):
            check_new_dataset(dataset_id, root, overwrite)
            staging = Path(tempfile.mkdtemp(dir=root, prefix=".ipe-gym-export-"))  # hidden: Minari lists past it
            try:
                with _datasets_path(staging), warnings.catch_warnings():
                    # Minari warns about each optional field left unset (author, permalink, eval env)
                    warnings.filterwarnings("ignore", message=r".*is set to None", category=UserWarning)
                    written = minari.create_dataset_from_buffers(
                        dataset_id,
                        buffers,
                        env=env,
                        algorithm_name=f"ipe-gym {dataset.metadata.get('trajectory')}",
                        author=author,
                        author_email=author_email,
                        code_permalink=code_permalink,
                        action_space=base.action_space,
                        observation_space=observation_space,
                        description=_description(dataset.metadata, len(buffers)),
                        data_format=DATA_FORMAT,
                        requirements=[f"ipe-gym=={dataset.metadata.get('package_version', '0.0.0')}"],
                    )
                    written.storage.update_metadata({"ipe_gym": dict(dataset.metadata)})
                namespace = dataset_id.rpartition("/")[0]
                if namespace:  # Minari's namespace metadata in the real root, as create_dataset writes it
                    from minari.namespace import create_namespace, list_local_namespaces

                    with _datasets_path(root):
                        if namespace not in list_local_namespaces():
                            create_namespace(namespace)
                target.parent.mkdir(parents=True, exist_ok=True)
                if target.exists():  # --overwrite: the old one out of the way, then the new one in
                    os.replace(target, staging / "replaced")
                os.replace(staging / dataset_id, target)
            finally:
                shutil.rmtree(staging, ignore_errors=True)
    finally:
        env.close()
    return target
