"""The temporal estimator's recipe (``ipe-gym models``, :mod:`ipe_gym.avoidance.models`): what its
flights fly, at which yaws and how many, and the flights' helpers: the dither check, and the DNNs'
sinusoids flown again with the dither, the temporal estimator's own test flights (and, as an
option, training flights)."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ipe_gym.avoidance.policies import MAX_TEMPORAL_DITHER, UNRECORDED_DITHER
from ipe_gym.data.collection import collect, read_dataset
from ipe_gym.data.trajectories import trajectory_arguments
from ipe_gym.learning.temporal_inputs import DEFAULT_CHANNELS

TEMPORAL_CONFIG = {"observations": {"channels": list(DEFAULT_CHANNELS)}}
# per surface: env id and manoeuvre parameters (d/R); the wall flights come no nearer than 2R, as
# the paper's. Each flight starts at 12R: its first second is the side shift's free-air reference, as
# an avoidance task's start is clear of its obstacles.
TEMPORAL_FLIGHTS = {
    "ground": ("IPEGround-v0", {"near": 1.3, "far": 12.0, "start": 12.0}),
    "ceiling": ("IPECeiling-v0", {"near": 1.3, "far": 12.0, "start": 12.0}),
    "wall": ("IPEWall-v0", {"near": 2.0, "far": 12.0, "start": 12.0}),
}
YAWS = (0.0, 30.0, 60.0, 90.0, 135.0, 180.0, 225.0, 300.0)  # degrees: every side of the body meets the wall
# per surface: the steady oblique approaches at the tasks' speeds (trajectory=approach), from 12 R in
# to the near distance and out again; a manoeuvre's waypoints seldom fly steadily near a surface
TEMPORAL_APPROACHES = {
    "ground": {"near": [1.5, 3.0], "far": 12.0},
    "ceiling": {"near": [1.5, 3.0], "far": 12.0},
    "wall": {"near": [2.0, 3.0], "far": 12.0},
}
# off by default: measured, they did not help in closed loop (docs/temporal/report.md, "The steady approach")
APPROACH_TRIALS, APPROACH_DURATION = 0, 20.0
# the feature manoeuvres: the ceiling manoeuvres' flights under a 0.3 m plate (assets/scenes/
# ceiling_feature.yaml) and within 0.15 m of its centre, so the rotors pass its edges; the procedural
# layouts' failures are under such plates (docs/temporal/report.md, "What the procedural collisions hit")
TEMPORAL_FEATURE = ("IPECeiling-v0", "ceiling_feature", {"near": 1.3, "far": 12.0, "start": 12.0, "lateral": 0.15})
FEATURE_TRIALS = 0
FEATURE_SEED = 7  # added to the recipe's seed: with the same seed they would retrace the ceiling manoeuvres' waypoints
TEMPORAL_TRIALS, TEMPORAL_DURATION = 400, 15.0
GUIDED_EPISODES = 120


def flown_dither(dataset: Path) -> float | None:
    """The dither (m) of the finished manoeuvre dataset at ``dataset``; None if there is none (a
    half-flown one that differs is refused by collect itself, naming the difference)."""
    if not dataset.is_file():
        return None
    params = read_dataset(dataset).metadata.get("trajectory_params", {})
    return float(params.get("dither", UNRECORDED_DITHER))  # the manoeuvre's own default, 1 cm


def fly_dithered_sinusoid(
    folder: Path, surface: str, sinusoid: Mapping[str, Any], dither: float, **options: Any
) -> Path:
    """The DNN's sinusoid flights of ``surface`` (their metadata ``sinusoid``) flown again with a
    vertical dither of ``dither`` m at 0.5 Hz: the same env, trials, duration and seed, so the same
    trial seeds and vehicles. Returns the dataset's path (kept, like every flight, for a resumed run).

    The sinusoid's ends move in by the dither (in d/R), so that the setpoints of a ground or a
    ceiling span the DNN's range and no more: at the near end the full dither took 13 of 20
    full-size ground flights into the ground, and the ceiling flights to 0.13 R, far inside any
    training range. A wall's ends move in too, by the same rule, though a vertical dither does not
    change its distance."""
    path = folder / "data" / f"{surface}_sinusoid_dithered.parquet"
    params = trajectory_arguments("sinusoid", sinusoid["trajectory_params"])
    inset = min(float(dither) / float(sinusoid["rotor_radius"]), (params["far"] - params["near"]) / 2)
    params.update(near=params["near"] + inset, far=params["far"] - inset, dither=float(dither))
    return collect(
        sinusoid["env_id"],
        path,
        trajectory="sinusoid",
        trajectory_params=params,
        trials=int(sinusoid["trials"]),
        duration=float(sinusoid["duration"]),
        seed=int(sinusoid["seed"]),
        config=TEMPORAL_CONFIG,
        **options,
    )


def check_dither(dither: float) -> None:
    """The temporal flights' dither amplitude, m: a number in [0, MAX_TEMPORAL_DITHER]."""
    if isinstance(dither, bool) or not isinstance(dither, (int, float)) or not 0 <= dither <= MAX_TEMPORAL_DITHER:
        raise ValueError(
            f"the temporal flights' dither must be a number of metres in [0, {MAX_TEMPORAL_DITHER}] (at 0.5 Hz its "
            f"speed adds to the manoeuvres' 0.2 m/s under the velocity cap of 0.25 m/s), got {dither!r}"
        )


def check_dithered_sinusoids(dithered_sinusoids: bool, dither: float) -> None:
    """Training on the dithered sinusoids needs a dither to fly them with."""
    if dithered_sinusoids and not dither:
        raise ValueError(
            "the dithered sinusoids (--temporal-dithered-sinusoids, dithered_sinusoids=) need a dither > 0 "
            "(--temporal-dither, dither=)"
        )


def dataset_names(paths: Sequence[str | Path], root: str | Path | None = None) -> list[str]:
    """The recipe's datasets as paths relative to the models folder ``root``, so that the folder
    moved or copied elsewhere holds the same recipe (a dataset's content is ``collect``'s to keep).
    Without ``root``, a stored recipe's: relative ones as they are; absolute ones (stored before
    this) relative to their common folder, which was that recipe's models folder."""
    names = [str(p) for p in paths]
    if root is None:
        if not any(os.path.isabs(name) for name in names):
            return names
        root = os.path.commonpath(names)
    return [os.path.relpath(os.path.abspath(name), os.path.abspath(root)) for name in names]
