"""Fit the obstacle-free Gaussian baseline of a vehicle from flights of its own (``ipe-gym baseline``).

The flights hover and move slowly (at most 0.0175 m/s, the paper's baseline speed) in the env's
arena with every obstacle but the floor removed, 30 R above the floor (or as high as the arena
allows), where no in-proximity effect reaches. ``ipe-gym baseline --data`` fits on a dataset's
flights instead (:func:`baseline_of_dataset`), e.g. real obstacle-free flights from ``ipe-gym
import crazyflie``.
"""

from __future__ import annotations

import hashlib
import json
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ipe_gym.atomic import check_writable
from ipe_gym.config import refuse_given
from ipe_gym.features.baseline import GaussianBaseline, fit_baseline
from ipe_gym.features.channels import ALL_CHANNELS
from ipe_gym.features.filters import check_cutoff, zero_phase_lowpass

if TYPE_CHECKING:
    from ipe_gym.data.collection import Dataset


def obstacle_free_config(env_id: str, config: Mapping[str, Any] | None = None) -> tuple[dict[str, Any], float]:
    """``config`` with the env's scene reduced to its floor and the start raised out of reach of
    it, and the env's control rate (Hz, its samples' rate); ValueError for an env id that is not
    ipe-gym's (found here, before anything flies)."""
    import gymnasium as gym

    import ipe_gym
    from ipe_gym.envs.base import ipe_env

    if env_id not in ipe_gym.ENV_IDS:
        raise ValueError(f"unknown env id {env_id!r}; known: {', '.join(ipe_gym.ENV_IDS)}")
    env = ipe_env(gym.make(env_id, config=config))
    arena_top = float(env.config["scene"]["arena"]["high"][2])
    height = min(30.0 * env.rotor_radius, arena_top - 0.3)
    control_hz = env.control_frequency
    env.close()
    overrides = dict(config or {})
    scene = dict(overrides.get("scene") or {})
    scene["obstacles"] = [{"type": "ground", "height": 0.0}]
    scene["start"] = {"position": [0.0, 0.0, height], "yaw": 0.0}
    overrides["scene"] = scene
    return overrides, control_hz


def make_baseline(
    env_id: str,
    out: str | Path,
    trials: int = 4,
    duration: float = 60.0,
    seed: int = 0,
    workers: int | None = None,
    config: Mapping[str, Any] | None = None,
    lowpass_hz: float | None = None,
    progress: bool = True,
    overwrite: bool = False,
) -> GaussianBaseline:
    """Fly obstacle-free trials of ``env_id``'s vehicle, fit N(mu, sigma) to every channel, save.

    An ``out`` fitted from the same flights (env, config, trials, duration, seed, cutoff, package
    version) is kept and returned without a flight; one of other flights is refused
    (:class:`ipe_gym.runs.OtherSettings`, naming what differs) unless ``overwrite``."""
    from ipe_gym.data.collection import collect, collection_spec, read_dataset, trial_seeds

    free, control_hz = obstacle_free_config(env_id, config)
    if lowpass_hz:  # checked before the flights, as the output is, not after them
        check_cutoff(lowpass_hz, control_hz)
    check_writable(out)
    spec = collection_spec(env_id, "free", trials, duration, seed, free, surface="ground")
    provenance = {
        "env_id": env_id,
        "trajectory": "free",
        "trials": trials,
        "duration": duration,
        "seed": seed,
        "trial_seeds": [list(pair) for pair in trial_seeds(seed, trials)],
        "lowpass_hz": lowpass_hz,
        "package_version": spec["package_version"],
        "config_sha256": _config_sha256(spec["config"]),
    }
    kept = _kept(Path(out), provenance, overwrite)
    if kept is not None:
        return kept
    with tempfile.TemporaryDirectory() as tmp:
        path = collect(
            env_id,
            Path(tmp) / "free.parquet",
            trajectory="free",
            trials=trials,
            duration=duration,
            seed=seed,
            workers=workers,
            config=free,
            surface="ground",
            progress=progress,
        )
        data = read_dataset(path)
    baseline = fit_baseline(_channel_samples(data, lowpass_hz), ALL_CHANNELS, data.metadata["vehicle"], provenance)
    baseline.save(out)
    return baseline


def _config_sha256(config: Any) -> str:
    """The fingerprint of a flown config that a baseline's provenance keeps."""
    return hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()


def _kept(out: Path, provenance: Mapping[str, Any], overwrite: bool) -> GaussianBaseline | None:
    """The baseline at ``out`` if it was fitted with ``provenance``; None if there is none there (or
    ``overwrite``); :class:`ipe_gym.runs.OtherSettings` naming what differs otherwise."""
    from ipe_gym.runs import OtherSettings, settings_differ

    if overwrite or not out.exists():
        return None
    try:
        stored = GaussianBaseline.load(out)
    except (ValueError, OSError) as exc:
        raise OtherSettings(f"{out} exists and is not an ipe-gym baseline ({exc}); use another --out") from None
    differs = settings_differ(stored.provenance, json.loads(json.dumps(provenance)))  # mine as stored
    if not differs:
        return stored
    raise OtherSettings(f"{out} holds a baseline fitted on other flights ({differs}); use another --out")


def _channel_samples(data: Dataset, lowpass_hz: float | None) -> np.ndarray:
    """(samples, channels) of every trial's signals, each trial low-passed on its own when asked."""
    trial = data.columns["trial"]
    blocks = []
    for t in np.unique(trial):
        block = np.stack([data.columns[c][trial == t] for c in ALL_CHANNELS], axis=1).astype(float)
        if lowpass_hz:
            block = zero_phase_lowpass(block, lowpass_hz, data.metadata["control_frequency"])
        blocks.append(block)
    return np.concatenate(blocks)


def baseline_of_dataset(
    path: str | Path,
    out: str | Path,
    lowpass_hz: float | None = None,
    flying_options: Mapping[str, bool] | None = None,
    overwrite: bool = False,
) -> GaussianBaseline:
    """Fit the baseline on the flights of a dataset (``ipe-gym baseline --data``), e.g. real flights
    imported with ``ipe-gym import crazyflie``, and save it.

    The flights must be obstacle-free: every row's distances at the ray cap ``d_max``, where no
    surface is in range; ValueError naming the nearest surface otherwise. ``flying_options``: the
    command's options of flying (``--trials``, ``--seed``, ...), each with whether it was given; a
    given one is refused with a ValueError before anything is read, as nothing flies. An ``out``
    fitted on the same file (its hash) and cutoff is kept; another is refused unless ``overwrite``."""
    from ipe_gym.data.collection import read_dataset
    from ipe_gym.physics.surfaces import SURFACES
    from ipe_gym.runs import file_sha256

    refuse_given(flying_options, "--data", "the baseline is fitted on the dataset's flights, nothing flies")
    data = read_dataset(path)
    missing = [
        *sorted({"trial", *ALL_CHANNELS, *(f"d_{s}" for s in SURFACES)} - set(data.columns)),
        *(f"metadata '{key}'" for key in ("control_frequency", "vehicle", "d_max") if key not in data.metadata),
    ]
    if missing:
        raise ValueError(
            f"dataset {path} lacks {', '.join(missing)} (write datasets with 'ipe-gym collect' or 'ipe-gym import')"
        )
    if len(data) < 2:
        raise ValueError(f"dataset {path} holds {len(data)} row(s): a baseline needs at least 2")
    cap = float(data.metadata["d_max"])
    for surface in SURFACES:
        distance = data.columns[f"d_{surface}"]
        if distance.min() < cap - 1e-9:
            raise ValueError(
                f"dataset {path} comes within {distance.min():.3f} m of the {surface} (trial "
                f"{int(data.columns['trial'][np.argmin(distance)])}): a baseline needs flights where no "
                f"surface is within the ray cap d_max = {cap:g} m"
            )
    provenance = {
        "data": str(Path(path).resolve()),
        "data_sha256": file_sha256(path),
        "source": data.metadata.get("source"),
        "env_id": data.metadata.get("env_id"),
        "trials": int(len(np.unique(data.columns["trial"]))),
        "lowpass_hz": lowpass_hz,
        "package_version": data.metadata.get("package_version"),
        "config_sha256": _config_sha256(data.metadata.get("config")),
    }
    identity = {key: value for key, value in provenance.items() if key != "data"}  # the hash says what it is
    kept = _kept(Path(out), identity, overwrite)
    if kept is not None:
        return kept
    baseline = fit_baseline(_channel_samples(data, lowpass_hz), ALL_CHANNELS, data.metadata["vehicle"], provenance)
    baseline.save(out)
    return baseline
