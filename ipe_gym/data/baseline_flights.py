"""Fit the obstacle-free Gaussian baseline of a vehicle from flights of its own (``ipe-gym baseline``).

The flights hover and move slowly (at most 0.0175 m/s, the paper's baseline speed) in the env's
arena with every obstacle but the floor removed, 30 R above the floor (or as high as the arena
allows), where no in-proximity effect reaches.
"""

from __future__ import annotations

import hashlib
import json
import tempfile
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ipe_gym.features.baseline import GaussianBaseline, fit_baseline
from ipe_gym.features.channels import ALL_CHANNELS
from ipe_gym.features.filters import zero_phase_lowpass


def obstacle_free_config(env_id: str, config: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """``config`` with the env's scene reduced to its floor and the start raised out of reach of it."""
    import gymnasium as gym

    import ipe_gym  # noqa: F401

    env = gym.make(env_id, config=config).unwrapped
    arena_top = float(env.config["scene"]["arena"]["high"][2])
    height = min(30.0 * env.rotor_radius, arena_top - 0.3)
    env.close()
    overrides = dict(config or {})
    scene = dict(overrides.get("scene") or {})
    scene["obstacles"] = [{"type": "ground", "height": 0.0}]
    scene["start"] = {"position": [0.0, 0.0, height], "yaw": 0.0}
    overrides["scene"] = scene
    return overrides


def make_baseline(env_id: str, out: str | Path, trials: int = 4, duration: float = 60.0, seed: int = 0,
                  workers: int | None = None, config: Mapping[str, Any] | None = None,
                  lowpass_hz: float | None = None, progress: bool = True) -> GaussianBaseline:
    """Fly obstacle-free trials of ``env_id``'s vehicle, fit N(mu, sigma) to every channel, save."""
    from ipe_gym.data.collection import collect, read_dataset

    free = obstacle_free_config(env_id, config)
    with tempfile.TemporaryDirectory() as tmp:
        path = collect(env_id, Path(tmp) / "free.parquet", trajectory="free", trials=trials, duration=duration,
                       seed=seed, workers=workers, config=free, surface="ground", progress=progress)
        data = read_dataset(path)
    trial = data.columns["trial"]
    blocks = []
    for t in np.unique(trial):
        block = np.stack([data.columns[c][trial == t] for c in ALL_CHANNELS], axis=1).astype(float)
        blocks.append(zero_phase_lowpass(block, lowpass_hz, data.metadata["control_frequency"]) if lowpass_hz else block)
    provenance = {
        "env_id": env_id, "trajectory": "free", "trials": trials, "duration": duration, "seed": seed,
        "trial_seeds": data.metadata["trial_seeds"], "lowpass_hz": lowpass_hz,
        "package_version": data.metadata["package_version"],
        "config_sha256": hashlib.sha256(json.dumps(data.metadata["config"], sort_keys=True).encode()).hexdigest(),
    }
    baseline = fit_baseline(np.concatenate(blocks), ALL_CHANNELS, data.metadata["vehicle"], provenance)
    baseline.save(out)
    return baseline
