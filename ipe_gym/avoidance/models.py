"""Train the estimators the avoidance policies load: one training run per obstacle in a models folder.

``train_models(out)`` flies, for ground, ceiling and wall, the baseline flights and the sinusoidal
training flights of the paper's protocol (the envs and distance ranges of ``ipe-gym reproduce``),
and trains one input configuration per obstacle: by default the paper's best one (I4 ground, I6
ceiling, I5 wall, Table III). The layout is the one :func:`ipe_gym.avoidance.policies.model_runs`
reads: ``<out>/<obstacle>/{baseline.json, data.parquet, run/}``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from ipe_gym.data.baseline_flights import make_baseline
from ipe_gym.data.collection import collect
from ipe_gym.learning.ensemble import TrainSettings
from ipe_gym.learning.sweep import train_sweep
from ipe_gym.physics.surfaces import SURFACES

# env id, sinusoid range (d/R), the paper's best input configuration
TRAINING = {
    "ground": ("IPEGround-v0", {"near": 1.3, "far": 8.0, "period": 60.0}, "I4"),
    "ceiling": ("IPECeiling-v0", {"near": 1.3, "far": 8.0, "period": 60.0}, "I6"),
    "wall": ("IPEWall-v0", {"near": 2.0, "far": 8.0, "period": 60.0}, "I5"),
}


def train_models(out: str | Path, obstacles: Sequence[str] = SURFACES, trials: int = 6,
                 duration: float = 60.0, networks: int = 16, epochs: int = 10, seed: int = 0,
                 configurations: Mapping[str, str] | None = None, workers: int | None = None,
                 progress: bool = True) -> dict[str, Path]:
    """Fly and train one run per obstacle; returns obstacle -> run folder. Resumable like its parts."""
    out = Path(out)
    runs = {}
    for obstacle in obstacles:
        if obstacle not in TRAINING:
            raise ValueError(f"unknown obstacle {obstacle!r}; known: {', '.join(TRAINING)}")
        env_id, params, best = TRAINING[obstacle]
        config = (configurations or {}).get(obstacle, best)
        folder = out / obstacle
        folder.mkdir(parents=True, exist_ok=True)
        baseline = folder / "baseline.json"
        if not baseline.exists():
            make_baseline(env_id, baseline, trials=2, duration=min(duration, 30.0), seed=seed, workers=workers,
                          progress=progress)
        data = folder / "data.parquet"
        if not data.exists():
            collect(env_id, data, trajectory="sinusoid", trials=trials, duration=duration, seed=seed, workers=workers,
                    trajectory_params=params, progress=progress)
        runs[obstacle] = train_sweep(data, [config], folder / "run", networks=networks, baseline=baseline, seed=seed,
                                     settings=TrainSettings(epochs=epochs), progress=progress)
    return runs
