"""The paper's accuracy, eq. (11): the mean over test samples of 1 - ``|d - d_hat|`` / d_max, its scale
d_max, and the numbers that say how much of an accuracy is skill: the mean absolute error and the
accuracy of a constant predictor.

The paper's d_max is "an upper bound on the DNN prediction range", read from the hover-command
curve of its Fig. 2(e). Ours is the same bound taken from the data: the far end of the training
range (:func:`accuracy_scale`). The env's ray cap (0.5 m = 13 R for cf134) is no such bound: the
training flights never reach it, and on that scale a constant guess at the median of a 1.3-6.3 R
sinusoid already scores 1 - (2.5 R x 2/pi) / 13 R = 88 %.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

# m: a distance the env capped equals its ray cap up to float rounding
RAY_CAP_TOLERANCE = 1e-6


def accuracy(d_true: np.ndarray, d_pred: np.ndarray, d_max: float) -> np.ndarray:
    """Accuracy of each estimator: d_true (N,), d_pred (N,) or (members, N) -> scalar or (members,)."""
    if not d_max > 0:
        raise ValueError(f"d_max must be > 0, got {d_max}")
    return 1.0 - mean_absolute_error(d_true, d_pred) / d_max


def mean_absolute_error(d_true: np.ndarray, d_pred: np.ndarray) -> np.ndarray:
    """Mean ``|d - d_hat|`` (m) of each estimator: d_true (N,), d_pred (N,) or (members, N)."""
    d_true, d_pred = np.asarray(d_true, dtype=float), np.asarray(d_pred, dtype=float)
    if d_true.size == 0 or d_pred.shape[-1] != d_true.shape[-1]:
        raise ValueError(f"need predictions for every one of the {d_true.size} test samples, got shape {d_pred.shape}")
    return np.mean(np.abs(d_true - d_pred), axis=-1)


@dataclass(frozen=True)
class AccuracyScale:
    """The d_max of eq. (11) for one dataset and obstacle, and the rule that gave it."""

    d_max: float  # m
    rotor_radius: float  # m
    source: str  # the rule, e.g. "the far end of the training sinusoid"

    @property
    def ratio(self) -> float:
        """d_max in rotor radii."""
        return self.d_max / self.rotor_radius

    def describe(self) -> str:
        return f"d_max = {self.d_max:.3f} m = {self.ratio:.1f} R, {self.source}"


def accuracy_scale(metadata: Mapping[str, Any], obstacle: str, train_distances: np.ndarray) -> AccuracyScale:
    """The d_max of eq. (11) for estimating ``obstacle``'s distance from a dataset: the far end of
    its training range. ``metadata`` is the dataset's (:func:`ipe_gym.data.collection.read_dataset`),
    ``train_distances`` the ``d_<obstacle>`` column (m) over the training split.

    The rules, first that applies:

    1. The trajectory follows ``obstacle`` (metadata ``surface``) and has a far bound (sinusoid,
       waypoints: ``far``; hover: the largest of ``ratios``): d_max = that bound (d/R) x
       ``rotor_radius``. The bound is metadata ``trajectory_far_ratio``, which ``collect`` writes.
       A dataset written before that key existed gives it by its stored ``trajectory`` and
       ``trajectory_params``, with the trajectory's current defaults for the parameters not
       stored. A bound beyond the env's ray cap (metadata ``d_max``) is cut to the cap: no label
       exceeds it.
    2. No far bound (route and free flights, a trajectory that follows another surface than
       ``obstacle``, a trajectory this version does not know, or none recorded): the largest
       training distance below the ray cap.
    3. No training distance below the ray cap (the obstacle is never in range): the ray cap.
    """
    radius, ray_cap = float(metadata["rotor_radius"]), float(metadata["d_max"])
    trajectory = metadata.get("trajectory")
    far, unknown = None, False
    if metadata.get("surface") == obstacle:
        if "trajectory_far_ratio" in metadata:
            far = metadata["trajectory_far_ratio"]
        elif trajectory is not None:
            from ipe_gym.data.trajectories import TRAJECTORIES, far_ratio  # here: ipe_gym.data pulls in the simulator

            unknown = trajectory not in TRAJECTORIES  # falls to rule 2
            if not unknown:
                far = far_ratio(trajectory, metadata.get("trajectory_params") or {})
    if far is not None:
        far = float(far)
        if far * radius >= ray_cap:
            return AccuracyScale(
                ray_cap, radius, f"the env's ray cap, below the far end of the training {trajectory} ({far:g} R)"
            )
        return AccuracyScale(far * radius, radius, f"the far end of the training {trajectory}")
    distances = np.asarray(train_distances, dtype=float)
    in_range = distances[distances < ray_cap - RAY_CAP_TOLERANCE]
    if trajectory is None:
        why = "the dataset records no trajectory"
    elif unknown:
        why = f"the training trajectory {trajectory!r} is unknown to this version"
    elif metadata.get("surface") != obstacle:
        why = f"the training {trajectory} follows the {metadata.get('surface')}"
    else:
        why = f"the training {trajectory} has no far bound"
    if in_range.size == 0:
        return AccuracyScale(ray_cap, radius, f"the env's ray cap: no training {obstacle} distance is below it ({why})")
    return AccuracyScale(
        float(in_range.max()), radius, f"the largest training {obstacle} distance below the ray cap ({why})"
    )


def constant_predictor(d_train: np.ndarray, d_test: np.ndarray, d_max: float) -> dict[str, float]:
    """The skill floor: the training split's median distance predicted for every test sample, scored
    by eq. (11) on ``d_max``. Returns its prediction (m), accuracy (fraction) and MAE (m)."""
    d_train = np.asarray(d_train, dtype=float)
    if d_train.size == 0:
        raise ValueError("the constant predictor needs training distances")
    prediction = float(np.median(d_train))
    guess = np.full(np.shape(d_test), prediction)
    return {
        "prediction_m": prediction,
        "accuracy": float(accuracy(d_test, guess, d_max)),
        "mae_m": float(mean_absolute_error(d_test, guess)),
    }


def summarize(scores: np.ndarray) -> dict[str, float]:
    """Median, interquartile range, min and max of per-network accuracies, in percent."""
    scores = 100.0 * np.asarray(scores, dtype=float)
    q25, median, q75 = np.percentile(scores, [25, 50, 75])
    return {
        "median": float(median),
        "iqr": float(q75 - q25),
        "min": float(scores.min()),
        "max": float(scores.max()),
        "networks": int(scores.size),
    }


def summarize_errors(errors: np.ndarray, rotor_radius: float) -> dict[str, float]:
    """The median over networks of each network's mean absolute error, in mm and in rotor radii."""
    median = float(np.median(np.asarray(errors, dtype=float)))
    return {"mae_mm": 1000.0 * median, "mae_R": median / rotor_radius}
