"""How good the temporal estimator is, on test trials, beside the paper's per-sample DNNs.

- **Accuracy**, eq. (11), per surface on the DNN run's own test trials and scale (the far end of
  its training sinusoid, :func:`ipe_gym.learning.accuracy.accuracy_scale`), with the constant
  predictor and the DNN's members on the same rows; the ensemble's point estimate is the median.
- **ASO**: eps_min of "the temporal estimator's members dominate the DNN's members", per surface.
  The members are the ensemble's own (a handful), the DNN's are its run's (its ``networks``).
- **Coverage** of the calibrated 90 % interval, per surface: on the rows its accuracy is scored on
  (beside it in the table), and on every test row.
- **Surface confusion**: true nearest surface (within ``near`` m; else "none") against the
  estimated nearest, for the temporal estimator and for the three per-surface DNNs side by side,
  as row-normalised matrices over the test rows of every dataset.
- **Wall side**: the angle between the estimated and the true wall side, per dataset, on the test
  rows with a wall within ``near`` m (the field pushes along this side, so an error of a few tens of
  degrees turns part of the push against the goal).
- **Other test flights** (:func:`evaluate_flights`): accuracy, coverage and confusion on flights
  that are not the DNN runs' own (the same trials flown with ``pf-temporal``'s dither), the DNNs'
  members scored on the same rows instead of read from their runs.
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
        return np.median(self.member_predictions(dataset), axis=0)

    def member_predictions(self, dataset: Any) -> np.ndarray:
        """(members, N) m, every member's estimate on every row of ``dataset`` (rows in trial order)."""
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
        return np.asarray(ensemble.predict(arrays.X))


def training_distances(data: WindowedData, test: np.ndarray, surface_sets: Mapping[str, int]) -> dict[str, np.ndarray]:
    """Per surface, its distances (m) on the training rows (not ``test``) of its dataset in ``data``:
    what the constant predictor's median is taken over."""
    return {s: data.distance[(data.source == k) & ~test, SURFACES.index(s)] for s, k in surface_sets.items()}


def accuracy_table(
    estimator: TemporalEstimator,
    estimate: Any,
    truth: np.ndarray,
    source: np.ndarray,
    surface_sets: Mapping[str, int],
    train_distances: Mapping[str, np.ndarray],
    dnn: Mapping[str, DNNRun] | None = None,
    dnn_scores: Mapping[str, np.ndarray] | None = None,
    seed: int = 0,
) -> dict[str, Any]:
    """Eq. (11) per surface on the test rows of its dataset (``surface_sets``: surface -> index in
    ``source``), with the constant predictor (the median of ``train_distances``, m), and beside
    the DNN's members: their scores on these rows if ``dnn_scores`` has the surface, else the
    run's own test scores (the same rows when the dataset is the run's). ``estimate`` and ``truth``
    (rows, 3) are the estimator's and the true distances on the test rows, ``source`` their datasets."""
    table: dict[str, Any] = {}
    for surface, k in surface_sets.items():
        s = SURFACES.index(surface)
        mine = source == k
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
            "constant": constant_predictor(train_distances[surface], d_true, d_max)["accuracy"],
            "coverage": float(coverage(estimate, truth, mine)[s]),  # on the rows the accuracy is scored on
        }
        if run is not None:
            given = (dnn_scores or {}).get(surface)
            scores = run.scores() if given is None else np.asarray(given, dtype=float)
            entry.update(
                {
                    "dnn_configuration": run.configuration,
                    "dnn_median": float(np.median(scores)),
                    "dnn_members": int(len(scores)),
                    "aso_temporal_over_dnn": aso(members, scores, seed=seed),
                    "aso_dnn_over_temporal": aso(scores, members, seed=seed),
                }
            )
        table[surface] = entry
    return table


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
    train_distances = training_distances(data, test, surface_sets)
    report["accuracy"] = accuracy_table(
        estimator, estimate, truth, data.source[rows], surface_sets, train_distances, dnn, seed=seed
    )
    true_class = nearest_class(truth, near)
    report["confusion_temporal"] = confusion(true_class, nearest_class(estimate.distance, near)).round(4).tolist()
    if dnn and all(surface in dnn for surface in SURFACES):
        predictions = dnn_medians(dnn, datasets, data, rows)
        report["confusion_dnn"] = confusion(true_class, nearest_class(predictions, near)).round(4).tolist()
    report["class_counts"] = np.bincount(true_class, minlength=len(CLASSES)).tolist()
    report["wall_side"] = wall_side_table(
        estimate.wall_side, data.wall_side[rows], truth[:, SURFACES.index("wall")], data.source[rows], names, near
    )
    return report


def _local_rows(data: WindowedData, rows: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Which of ``rows`` (indices into ``data``) are dataset k's (a mask over ``rows``), and their
    row indices inside dataset k (its rows are stacked in order)."""
    mine = data.source[rows] == k
    if not mine.any():
        return mine, np.zeros(0, dtype=int)
    return mine, rows[mine] - int(np.flatnonzero(data.source == k)[0])


def dnn_medians(
    dnn: Mapping[str, DNNRun],
    datasets: Sequence[Any],
    data: WindowedData,
    rows: np.ndarray,
    known: Mapping[tuple[str, int], np.ndarray] | None = None,
) -> np.ndarray:
    """(len(rows), 3) m: each surface's DNN (members' median) on ``rows`` of the stacked ``datasets``;
    ``known`` holds medians already computed, by (surface, dataset index), on every row of that dataset."""
    predictions = np.zeros((len(rows), len(SURFACES)))
    for k, dataset in enumerate(datasets):
        mine, local = _local_rows(data, rows, k)
        if mine.any():
            for s, surface in enumerate(SURFACES):
                given = (known or {}).get((surface, k))
                predictions[mine, s] = (dnn[surface].predict(dataset) if given is None else given)[local]
    return predictions


def evaluate_flights(
    estimator: TemporalEstimator,
    data: WindowedData,
    test: np.ndarray,
    datasets: Sequence[Any],
    surface_sets: Mapping[str, int],
    train_distances: Mapping[str, np.ndarray],
    dnn: Mapping[str, DNNRun],
    near: float,
    seed: int = 0,
) -> dict[str, Any]:
    """Accuracy (with the DNN's members scored on the same rows), coverage and surface confusion on
    other test flights than the DNN runs' own: one dataset per surface (``surface_sets``), e.g. the
    runs' test trials flown again with the dither that ``pf-temporal`` asks for. ``test`` marks
    their test rows in ``data``, the stack of ``datasets``; ``train_distances`` (m) give the
    constant predictor, as in :func:`evaluate_temporal`."""
    rows = np.flatnonzero(test)
    estimate = estimator.predict_rows(data, rows)
    truth = data.distance[rows]
    scores, medians = {}, {}
    for surface, k in surface_sets.items():
        mine, local = _local_rows(data, rows, k)
        members = dnn[surface].member_predictions(datasets[k])
        medians[surface, k] = np.median(members, axis=0)  # for the confusion: each ensemble runs once
        scores[surface] = accuracy(truth[mine, SURFACES.index(surface)], members[:, local], dnn[surface].d_max)
    true_class = nearest_class(truth, near)
    part = {
        "test_rows": int(len(rows)),
        "coverage": dict(zip(SURFACES, coverage(estimate, truth).round(4).tolist(), strict=True)),
        "accuracy": accuracy_table(
            estimator, estimate, truth, data.source[rows], surface_sets, train_distances, dnn, scores, seed
        ),
        "confusion_temporal": confusion(true_class, nearest_class(estimate.distance, near)).round(4).tolist(),
        "class_counts": np.bincount(true_class, minlength=len(CLASSES)).tolist(),
    }
    if all(surface in dnn for surface in SURFACES):  # the DNNs' nearest surface needs all three
        predictions = dnn_medians(dnn, datasets, data, rows, medians)
        part["confusion_dnn"] = confusion(true_class, nearest_class(predictions, near)).round(4).tolist()
    return part


def _accuracy_lines(part: Mapping[str, Any], paper: Mapping[str, float]) -> list[str]:
    lines = [
        "| surface | paper, best physical (%) | temporal (%) | DNN median (%) | constant (%) | "
        "ASO eps_min temporal over DNN | 90 % interval coverage, these rows (%) |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for surface, entry in part["accuracy"].items():
        dnn, covered = entry.get("dnn_median"), entry.get("coverage")  # reports from before it have none
        lines.append(
            f"| {surface} | {paper.get(surface, float('nan')):.2f} | {100 * entry['temporal']:.2f} | "
            f"{'-' if dnn is None else f'{100 * dnn:.2f}'} | {100 * entry['constant']:.2f} | "
            f"{entry.get('aso_temporal_over_dnn', float('nan')):.3f} | "
            f"{'-' if covered is None else f'{100 * covered:.1f}'} |"
        )
    every = ", ".join(f"{surface} {100 * value:.1f} %" for surface, value in part["coverage"].items())
    return [
        *lines,
        "",
        f"90 % interval coverage on all {part['test_rows']} test rows of this table's flights: {every}.",
    ]


def _confusion_lines(part: Mapping[str, Any], near_m: float) -> list[str]:
    lines = [
        f"Surface confusion on {part['test_rows']} test rows (row: true nearest surface within "
        f"{near_m * 1000:.0f} mm, column: estimated; rows sum to 1):",
        "",
    ]
    for key, title in (("confusion_temporal", "temporal estimator"), ("confusion_dnn", "paper's per-sample DNNs")):
        if key not in part:
            continue
        lines += [
            f"**{title}**",
            "",
            "| true \\ estimated | " + " | ".join(CLASSES) + " | rows |",
            "| --- |" + " ---: |" * (len(CLASSES) + 1),
        ]
        for c, row in enumerate(part[key]):
            cells = " | ".join("-" if v != v else f"{v:.2f}" for v in row)
            lines.append(f"| {CLASSES[c]} | {cells} | {part['class_counts'][c]} |")
        lines.append("")
    return lines


def report_markdown(report: Mapping[str, Any], paper: Mapping[str, float]) -> str:
    """The report's tables in Markdown; ``paper`` holds the paper's best physical accuracy per surface (%)."""
    lines = _accuracy_lines(report, paper)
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
    lines += ["", *_confusion_lines(report, report["near_m"])]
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
    flown = report.get("dithered")
    if flown:  # reports from before it, and recipes without a dither, have none
        lines += [
            f"The same test trials flown with the dither that `pf-temporal` asks for ({100 * flown['dither_m']:g} cm "
            "at 0.5 Hz; the same trial seeds, so the same vehicles; the DNNs' members scored on these rows):",
            "",
            *_accuracy_lines(flown, paper),
            "",
            *_confusion_lines(flown, report["near_m"]),
        ]
    return "\n".join(lines)
