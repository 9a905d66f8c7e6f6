"""Report a trained run (``ipe-gym evaluate``): the accuracy table, the ASO matrix, box plots of the
per-network accuracies (like the paper's Fig. 4(d) and 6(a)) and distance traces (Fig. 5)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Sequence

import numpy as np

from ipe_gym.learning.accuracy import summarize
from ipe_gym.learning.sweep import load_npz, read_scores
from ipe_gym.runs import read_json
from ipe_gym.stats import aso_matrix

TAU = 0.2  # the paper's threshold on eps_min


def evaluate_run(run: str | Path, num_bootstrap: int = 1000, seed: int = 0, compare: Sequence[str] | None = None,
                 correction: str = "bonferroni") -> dict:
    """Print the table and the ASO matrix; write ``boxplot.png``, ``traces.png`` and ``report.json``.

    ``compare`` picks the configurations of the ASO matrix (default: all); the correction for
    multiple comparisons counts their pairs only, as the paper's tables do. ``correction``:
    ``"bonferroni"`` (alpha / m, the paper's) or ``"deepsig"`` (deepsig's rule, for comparison)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = Path(run)
    scores = read_scores(run)
    names = list(scores)
    summary = {name: summarize(values) for name, values in scores.items()}
    power = read_json(run / "power_model.json", "power model") if (run / "power_model.json").exists() else {}
    print(f"{'config':<12} {'networks':>8} {'median %':>9} {'IQR %':>7} {'min %':>7} {'max %':>7}")
    for name in names:
        s = summary[name]
        print(f"{name:<12} {s['networks']:>8} {s['median']:>9.2f} {s['iqr']:>7.2f} {s['min']:>7.2f} {s['max']:>7.2f}")
    if power.get("fitted"):
        print(f"{'power model':<12} {1:>8} {100 * power['accuracy']:>9.2f}")
    matrix = None
    compared = [n for n in (compare or names) if n in scores]
    if len(compared) >= 2:
        _, matrix = aso_matrix({n: scores[n] for n in compared}, num_bootstrap=num_bootstrap, seed=seed,
                               correction=correction)
        width = max(10, max(len(n) for n in compared) + 2)
        pairs = len(compared) * (len(compared) - 1) // 2
        print(f"\neps_min (row vs column; < {TAU} means the row almost stochastically dominates; "
              f"{correction} correction over {pairs} pairs at alpha = 0.05)")
        print(" " * width + "".join(f"{n:>{width}}" for n in compared))
        for i, name in enumerate(compared):
            print(f"{name:<{width}}" + "".join(f"{'-':>{width}}" if i == j else f"{matrix[i, j]:>{width}.2f}"
                                               for j in range(len(compared))))

    fig, ax = plt.subplots(figsize=(1.6 * len(names) + 2, 4), constrained_layout=True)
    ax.boxplot([100 * scores[n] for n in names], tick_labels=names)
    if power.get("fitted"):
        ax.axhline(100 * power["accuracy"], color="tab:red", ls="--", label="power model")
        ax.legend()
    ax.set_ylabel("accuracy, eq. (11) (%)")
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

    best = max(names, key=lambda n: summary[n]["median"])
    saved = load_npz(run / f"{best}.npz")
    power_trace = load_npz(run / "power_model.npz") if (run / "power_model.npz").exists() else None
    from ipe_gym.data.plots import traces_figure  # here: ipe_gym.data pulls in the simulator

    settings = read_json(run / "run.json", "run settings") if (run / "run.json").exists() else {}
    fig = traces_figure(saved, best, settings.get("obstacle"), power_trace)
    fig.savefig(run / "traces.png", dpi=120)
    plt.close(fig)
    report = {"summary": summary, "power_model": power, "configs": names, "compared": compared,
              "aso": None if matrix is None else np.where(np.isnan(matrix), None, matrix).tolist(),
              "aso_correction": correction}
    (run / "report.json").write_text(json.dumps(report, indent=2))
    return report
