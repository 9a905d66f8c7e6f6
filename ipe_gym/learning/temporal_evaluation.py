"""How good the temporal estimator is, on test trials, beside the paper's per-sample DNNs.

- **Accuracy**, eq. (11), per surface on the DNN run's own test trials and scale (the far end of
  its training sinusoid, :func:`ipe_gym.learning.accuracy.accuracy_scale`), with the constant
  predictor and the DNN's members on the same rows; the ensemble's point estimate is the median.
- **ASO**: eps_min of "the temporal estimator's members dominate the DNN's members", per surface.
  The members are the ensemble's own (a handful), the DNN's are its run's (its ``networks``).
- **Coverage** of the calibrated 90 % interval on every test row, per surface.
- **Surface confusion**: true nearest surface (within ``near`` m; else "none") against the
  estimated nearest, for the temporal estimator and for the three per-surface DNNs side by side,
  as row-normalised matrices over the test rows of every dataset.
- **Wall side**: the angle between the estimated and the true wall side, per dataset, on the test
  rows with a wall within ``near`` m (the field pushes along this side, so an error of a few tens of
  degrees turns part of the push against the goal).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ipe_gym.learning.accuracy import accuracy, constant_predictor
from ipe_gym.learning.temporal import TemporalEstimator
from ipe_gym.learning.temporal_calibration import coverage, fit_lag
from ipe_gym.learning.temporal_inputs import WindowedData
from ipe_gym.physics.surfaces import SURFACES
from ipe_gym.stats.aso import aso

CLASSES = (*SURFACES, "none")


def nearest_class(distance: np.ndarray, near: float) -> np.ndarray:
    """(N,) index into CLASSES: the surface with the smallest distance (N, 3) if within ``near`` m, else none."""
    closest = np.argmin(distance, axis=1)
    return np.where(distance[np.arange(len(distance)), closest] < near, closest, len(SURFACES))


def confusion(true: np.ndarray, estimated: np.ndarray) -> np.ndarray:
    """(4, 4) row-normalised counts: row = true class, column = estimated (NaN for an empty row)."""
    counts = np.zeros((len(CLASSES), len(CLASSES)))
    np.add.at(counts, (true, estimated), 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return counts / counts.sum(axis=1, keepdims=True)


def side_turn_deg(estimated: np.ndarray, true: np.ndarray) -> np.ndarray:
    """(N,) degrees in (-180, 180], the turn from the true side to the estimated one (N, 2 each, in
    one frame), counter-clockwise positive; neither need be unit length."""
    cross = true[:, 0] * estimated[:, 1] - true[:, 1] * estimated[:, 0]
    return np.degrees(np.arctan2(cross, np.sum(estimated * true, axis=1)))


def side_error_deg(estimated: np.ndarray, true: np.ndarray) -> np.ndarray:
    """(N,) degrees in [0, 180] between the sides: the size of :func:`side_turn_deg`."""
    return np.abs(side_turn_deg(estimated, true))


def wall_side_table(
    estimated: np.ndarray,
    true: np.ndarray,
    d_wall: np.ndarray,
    source: np.ndarray,
    names: Sequence[str],
    near: float,
) -> dict[str, dict[str, float | int]]:
    """Per dataset (``source`` indexes ``names``) with a wall within ``near`` m on some row: its rows
    there, and the median and 90th percentile of :func:`side_error_deg` in degrees."""
    close = (d_wall < near) & (np.linalg.norm(true, axis=1) > 0.5)  # a zero side: no wall labelled
    errors = side_error_deg(estimated, true)
    table: dict[str, dict[str, float | int]] = {}
    for k, name in enumerate(names):
        mine = close & (source == k)
        if mine.any():
            median, p90 = np.percentile(errors[mine], [50, 90])
            table[name] = {
                "rows": int(mine.sum()),
                "median_deg": round(float(median), 2),
                "p90_deg": round(float(p90), 2),
            }
    return table


@dataclass(frozen=True)
class DNNRun:
    """One surface's per-sample DNN run: its folder, best configuration and test-trial scores."""

    surface: str
    run: Path
    configuration: str
    d_max: float  # m, the run's accuracy scale

    def scores(self) -> np.ndarray:
        from ipe_gym.learning.sweep import read_scores

        return np.asarray(read_scores(self.run)[self.configuration], dtype=float)

    def predict(self, dataset: Any) -> np.ndarray:
        """(N,) m, the members' median on every row of ``dataset`` (rows in trial order)."""
        from ipe_gym.data.inputs import load_inputs
        from ipe_gym.learning.ensemble import Ensemble
        from ipe_gym.learning.sweep import parse_configuration, read_settings

        settings = read_settings(self.run)
        base, window = parse_configuration(self.configuration, settings.get("window", 40))
        baseline = settings.get("baseline")
        if baseline and not Path(baseline).is_file():
            baseline = self.run.parent / "baseline.json"
        arrays = load_inputs(
            dataset, base, self.surface, baseline=baseline, window=window, lowpass_hz=settings.get("lowpass_hz")
        )
        ensemble, _ = Ensemble.load(self.run / f"{self.configuration}.pt")
        return np.median(ensemble.predict(arrays.X), axis=0)


def evaluate_temporal(
    estimator: TemporalEstimator,
    data: WindowedData,
    test: np.ndarray,
    datasets: Sequence[Any],
    names: Sequence[str],
    surface_sets: Mapping[str, int],
    dnn: Mapping[str, DNNRun] | None = None,
    near: float | None = None,
    seed: int = 0,
) -> dict[str, Any]:
    """The report's numbers (module docstring) as a JSON-ready dict.

    ``test`` (rows,) bool marks the test rows of ``data`` (whole trials); ``datasets`` and
    ``names`` are the stacked datasets in order; ``surface_sets`` maps a surface to the index of
    its DNN run's dataset (the paper's sinusoid flights); ``near`` (m, default 5 R) is the
    distance within which a surface counts as the nearest one.
    """
    radius = float(datasets[0].metadata["rotor_radius"])
    near = 5.0 * radius if near is None else near
    rows = np.flatnonzero(test)
    estimate = estimator.predict_rows(data, rows)
    truth = data.distance[rows]
    report: dict[str, Any] = {
        "near_m": near,
        "rotor_radius": radius,
        "d_cap": estimator.d_cap,
        "interval": estimator.settings.interval,
        "coverage": dict(zip(SURFACES, coverage(estimate, truth).round(4).tolist(), strict=True)),
        "test_rows": int(len(rows)),
        "datasets": list(names),
        # the delay the median trails the truth by: fitted on validation trials, and measured here
        "lag_fitted_s": None if estimator.lag is None else dict(zip(SURFACES, estimator.lag.tolist(), strict=True)),
        "lag_test_s": dict(
            zip(SURFACES, fit_lag(estimate, truth, data.group[rows], estimator.control_hz, rows).tolist(), strict=True)
        ),
    }
    accuracy_table: dict[str, Any] = {}
    for surface, k in surface_sets.items():
        s = SURFACES.index(surface)
        mine = data.source[rows] == k
        d_true = truth[mine, s]
        run = (dnn or {}).get(surface)
        d_max = run.d_max if run is not None else float(d_true.max())
        member_points = np.minimum(estimator.d_cap * np.exp(estimate.members[:, mine, s]), estimator.d_cap)
        members = accuracy(d_true, member_points, d_max)
        entry = {
            "d_max": d_max,
            "rows": int(mine.sum()),
            "temporal": float(accuracy(d_true, estimate.distance[mine, s], d_max)),
            "temporal_members": members.round(5).tolist(),
        }
        train_rows = (data.source == k) & ~test
        entry["constant"] = constant_predictor(data.distance[train_rows, s], d_true, d_max)["accuracy"]
        if run is not None:
            scores = run.scores()
            entry.update(
                {
                    "dnn_configuration": run.configuration,
                    "dnn_median": float(np.median(scores)),
                    "dnn_members": int(len(scores)),
                    "aso_temporal_over_dnn": aso(members, scores, seed=seed),
                    "aso_dnn_over_temporal": aso(scores, members, seed=seed),
                }
            )
        accuracy_table[surface] = entry
    report["accuracy"] = accuracy_table
    true_class = nearest_class(truth, near)
    report["confusion_temporal"] = confusion(true_class, nearest_class(estimate.distance, near)).round(4).tolist()
    if dnn and all(surface in dnn for surface in SURFACES):
        predictions = np.zeros_like(truth)
        for k, dataset in enumerate(datasets):
            mine = data.source[rows] == k
            if not mine.any():
                continue
            first = int(np.flatnonzero(data.source == k)[0])
            local = rows[mine] - first  # row index inside dataset k (its rows are stacked in order)
            for s, surface in enumerate(SURFACES):
                predictions[mine, s] = dnn[surface].predict(dataset)[local]
        report["confusion_dnn"] = confusion(true_class, nearest_class(predictions, near)).round(4).tolist()
    report["class_counts"] = np.bincount(true_class, minlength=len(CLASSES)).tolist()
    report["wall_side"] = wall_side_table(
        estimate.wall_side, data.wall_side[rows], truth[:, SURFACES.index("wall")], data.source[rows], names, near
    )
    return report


def report_markdown(report: Mapping[str, Any], paper: Mapping[str, float]) -> str:
    """The report's tables in Markdown; ``paper`` holds the paper's best physical accuracy per surface (%)."""
    lines = [
        "| surface | paper, best physical (%) | temporal (%) | DNN median (%) | constant (%) | "
        "ASO eps_min temporal over DNN | 90 % interval coverage (%) |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for surface, entry in report["accuracy"].items():
        dnn = entry.get("dnn_median")
        lines.append(
            f"| {surface} | {paper.get(surface, float('nan')):.2f} | {100 * entry['temporal']:.2f} | "
            f"{'-' if dnn is None else f'{100 * dnn:.2f}'} | {100 * entry['constant']:.2f} | "
            f"{entry.get('aso_temporal_over_dnn', float('nan')):.3f} | {100 * report['coverage'][surface]:.1f} |"
        )
    if "lag_test_s" in report:  # reports from before the lag fit have none
        fitted = report.get("lag_fitted_s") or {}
        cells = ", ".join(
            f"{surface} {fitted[surface]:.2f} s" if surface in fitted else f"{surface} -" for surface in SURFACES
        )
        tested = ", ".join(f"{surface} {value:.2f} s" for surface, value in report["lag_test_s"].items())
        lines += [
            "",
            f"Lag, the delay of the true distance the median matches best: fitted on the validation "
            f"trials {cells}; on these test trials {tested}.",
        ]
    lines += [
        "",
        f"Surface confusion on {report['test_rows']} test rows (row: true nearest surface within "
        f"{report['near_m'] * 1000:.0f} mm, column: estimated; rows sum to 1):",
        "",
    ]
    for key, title in (("confusion_temporal", "temporal estimator"), ("confusion_dnn", "paper's per-sample DNNs")):
        if key not in report:
            continue
        lines += [
            f"**{title}**",
            "",
            "| true \\ estimated | " + " | ".join(CLASSES) + " | rows |",
            "| --- |" + " ---: |" * (len(CLASSES) + 1),
        ]
        for c, row in enumerate(report[key]):
            cells = " | ".join("-" if v != v else f"{v:.2f}" for v in row)
            lines.append(f"| {CLASSES[c]} | {cells} | {report['class_counts'][c]} |")
        lines.append("")
    if report.get("wall_side"):  # reports from before it have none
        lines += [
            f"Wall side: the angle between the estimated and the true side, on the test rows with a wall "
            f"within {report['near_m'] * 1000:.0f} mm:",
            "",
            "| flights | rows | median (deg) | 90th percentile (deg) |",
            "| --- | ---: | ---: | ---: |",
        ]
        for name, entry in report["wall_side"].items():
            lines.append(f"| {name} | {entry['rows']} | {entry['median_deg']:.1f} | {entry['p90_deg']:.1f} |")
        lines.append("")
    return "\n".join(lines)
