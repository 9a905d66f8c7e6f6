"""Report a trained run (``ipe-gym evaluate``): the accuracy table, the ASO matrix, box plots of the
per-network accuracies (like the paper's Fig. 4(d) and 6(a)) and distance traces (Fig. 5).

Beside every accuracy the table prints what it means: the scale d_max it is relative to, each
configuration's mean absolute error in mm and in rotor radii, and the accuracy of the constant
predictor (the training split's median distance), the skill floor."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ipe_gym.learning.accuracy import AccuracyScale, summarize, summarize_errors
from ipe_gym.learning.sweep import load_npz, read_constant, read_errors, read_scores, run_scale
from ipe_gym.runs import read_json
from ipe_gym.stats import aso_matrix
from ipe_gym.stats.aso import Correction

TAU = 0.2  # the paper's threshold on eps_min
MAE_NOTE = "MAE: the median over networks of each network's mean absolute error on the test trials."


@dataclass(frozen=True)
class ReferenceEstimator:
    """An estimator to read the networks' accuracy against: the power model or the constant predictor."""

    label: str
    accuracy: float  # %
    mae_mm: float
    mae_R: float


@dataclass(frozen=True)
class RunAccuracy:
    """A run's accuracies (eq. (11)) and what they mean: the scale, the MAE, the reference estimators."""

    scores: dict[str, np.ndarray]  # config -> per-network accuracies (fractions)
    summary: dict[str, dict[str, float]]  # config -> summarize() and summarize_errors()
    scale: AccuracyScale
    power_model: dict[str, Any]  # power_model.json; {} if the run has none
    constant: dict[str, float] | None  # constant.json; None for a run trained before it was stored

    def references(self) -> list[ReferenceEstimator]:
        """The fitted power model and the constant predictor, scored on the run's d_max."""
        radius, rows = self.scale.rotor_radius, []
        if self.power_model.get("fitted"):
            # a power model fitted before mae_m was stored: its MAE by eq. (11)
            error = self.power_model.get("mae_m", (1 - self.power_model["accuracy"]) * self.scale.d_max)
            rows.append(
                ReferenceEstimator("power model", 100 * self.power_model["accuracy"], 1000 * error, error / radius)
            )
        if self.constant is not None:
            error = self.constant["mae_m"]
            rows.append(ReferenceEstimator("constant", 100 * self.constant["accuracy"], 1000 * error, error / radius))
        return rows

    def notes(self) -> list[str]:
        """What the table's numbers are relative to, one sentence a line."""
        lines = [f"Eq. (11) on {self.scale.describe()}.", MAE_NOTE]
        if self.constant is None:
            lines.append(
                "Constant predictor: not stored in this run (trained before constant.json existed); "
                "train it again into a new folder for it."
            )
        else:
            prediction = self.constant["prediction_m"]
            lines.append(
                f"Constant: the training split's median distance, {prediction:.3f} m = "
                f"{prediction / self.scale.rotor_radius:.1f} R, predicted for every test sample."
            )
        return lines

    def table(self) -> list[str]:
        """The accuracy table as printed lines, with its notes."""
        lines = [
            f"{'config':<12} {'networks':>8} {'median %':>9} {'IQR %':>7} {'min %':>7} {'max %':>7} "
            f"{'MAE mm':>7} {'MAE R':>6}"
        ]
        for name, s in self.summary.items():
            lines.append(
                f"{name:<12} {s['networks']:>8} {s['median']:>9.2f} {s['iqr']:>7.2f} {s['min']:>7.2f} "
                f"{s['max']:>7.2f} {s['mae_mm']:>7.1f} {s['mae_R']:>6.2f}"
            )
        for row in self.references():
            lines.append(
                f"{row.label:<12} {1:>8} {row.accuracy:>9.2f} {'':>7} {'':>7} {'':>7} {row.mae_mm:>7.1f} "
                f"{row.mae_R:>6.2f}"
            )
        return lines + self.notes()


def run_accuracy(run: str | Path) -> RunAccuracy:
    """The accuracies of a trained run, their MAE, scale and reference estimators."""
    run = Path(run)
    scores, errors, scale = read_scores(run), read_errors(run), run_scale(run)
    summary = {
        name: {**summarize(values), **summarize_errors(errors[name], scale.rotor_radius)}
        for name, values in scores.items()
    }
    power = read_json(run / "power_model.json", "power model") if (run / "power_model.json").exists() else {}
    return RunAccuracy(scores, summary, scale, power, read_constant(run))


def evaluate_run(
    run: str | Path,
    num_bootstrap: int = 1000,
    seed: int = 0,
    compare: Sequence[str] | None = None,
    correction: Correction = "bonferroni",
) -> dict:
    """Print the table and the ASO matrix; write ``boxplot.png``, ``traces.png`` and ``report.json``.

    ``compare`` picks the configurations of the ASO matrix (default: all); the correction for
    multiple comparisons counts their pairs only, as the paper's tables do. ``correction``:
    ``"bonferroni"`` (alpha / m, the paper's) or ``"deepsig"`` (deepsig's rule, for comparison)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = Path(run)
    measured = run_accuracy(run)
    scores, summary, power, constant = measured.scores, measured.summary, measured.power_model, measured.constant
    names = list(scores)
    best = max(names, key=lambda n: summary[n]["median"])
    # read before anything is printed or drawn: a missing or damaged file is the only output
    saved = load_npz(run / f"{best}.npz")
    power_trace = load_npz(run / "power_model.npz") if (run / "power_model.npz").exists() else None
    print("\n".join(measured.table()))
    matrix = None
    compared = [n for n in (compare or names) if n in scores]
    if len(compared) >= 2:
        _, matrix = aso_matrix(
            {n: scores[n] for n in compared}, num_bootstrap=num_bootstrap, seed=seed, correction=correction
        )
        width = max(10, max(len(n) for n in compared) + 2)
        pairs = len(compared) * (len(compared) - 1) // 2
        print(
            f"\neps_min (row vs column; < {TAU} means the row almost stochastically dominates; "
            f"{correction} correction over {pairs} pairs at alpha = 0.05)"
        )
        print(" " * width + "".join(f"{n:>{width}}" for n in compared))
        for i, name in enumerate(compared):
            print(
                f"{name:<{width}}"
                + "".join(f"{'-':>{width}}" if i == j else f"{matrix[i, j]:>{width}.2f}" for j in range(len(compared)))
            )

    fig, ax = plt.subplots(figsize=(1.6 * len(names) + 2, 4), constrained_layout=True)
    ax.boxplot([100 * scores[n] for n in names], tick_labels=names)
    if power.get("fitted"):
        ax.axhline(100 * power["accuracy"], color="tab:red", ls="--", label="power model")
    if constant is not None:
        ax.axhline(100 * constant["accuracy"], color="tab:gray", ls=":", label="constant (training median)")
    if power.get("fitted") or constant is not None:
        ax.legend()
    ax.set_ylabel(f"accuracy, eq. (11) (%), d_max = {measured.scale.ratio:.1f} R")
    ax.set_title(f"{summary[names[0]]['networks']} networks per input configuration")
    fig.savefig(run / "boxplot.png", dpi=120)
    plt.close(fig)

    windowed = sorted((n for n in names if "@" in n), key=lambda n: (n.split("@")[0], int(n.split("@")[1])))
    if windowed:
        fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
        for base in sorted({n.split("@")[0] for n in windowed}):
            runs = [n for n in windowed if n.split("@")[0] == base]
            w = [int(n.split("@")[1]) for n in runs]
            med = np.array([summary[n]["median"] for n in runs])
            iqr = np.array([summary[n]["iqr"] for n in runs])
            ax.errorbar(w, med, yerr=iqr / 2, marker="o", capsize=3, label=base)
        ax.set_xscale("log")
        ax.set_xlabel("pseudo-entropy window $w_h$ (samples)")
        ax.set_ylabel("median accuracy (%), bars: IQR")
        ax.set_title("window sweep (paper Fig. 4(c))")
        ax.legend()
        fig.savefig(run / "windows.png", dpi=120)
        plt.close(fig)

    from ipe_gym.data.plots import traces_figure  # here: ipe_gym.data pulls in the simulator

    settings = read_json(run / "run.json", "run settings") if (run / "run.json").exists() else {}
    fig = traces_figure(saved, best, settings.get("obstacle"), power_trace)
    fig.savefig(run / "traces.png", dpi=120)
    plt.close(fig)
    scale = measured.scale
    report = {
        "summary": summary,
        "power_model": power,
        "constant": constant,
        "configs": names,
        "compared": compared,
        "d_max": {"m": scale.d_max, "R": scale.ratio, "source": scale.source, "text": scale.describe()},
        "references": [asdict(row) for row in measured.references()],
        "aso": None if matrix is None else [[None if np.isnan(v) else float(v) for v in row] for row in matrix],
        "aso_correction": correction,
    }
    (run / "report.json").write_text(json.dumps(report, indent=2))
    return report
