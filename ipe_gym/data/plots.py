"""Pictures of datasets: motor command against normalised distance, like the paper's Fig. 2(d)-(f)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ipe_gym.atomic import refuse_folder
from ipe_gym.data.collection import read_dataset
from ipe_gym.physics.surfaces import SURFACES

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def plot_dataset(path: str | Path, out: str | Path, bins: int = 20) -> Path:
    """For each surface the dataset's flights approach, the mean motor command (ground, ceiling)
    or the front-minus-back pair difference in % of the mean (wall) against d/R: bin means with a
    band of one standard deviation, over the raw samples. ``out`` without a suffix gets ``.png``
    (the path returned is the file written)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    refuse_folder(out)
    if not out.suffix:
        out = out.with_suffix(".png")
    data = read_dataset(path)
    c, radius, d_max = data.columns, float(data.metadata["rotor_radius"]), float(data.metadata["d_max"])
    motors = [name for name in c if name.startswith("motor_") and name[6:].isdigit()]
    if not motors:  # recorded with --channels that leave the motors out
        raise ValueError(f"{path} has no motor command columns (motor_1, ...): collect it with the motor channel")
    mean_u = np.mean([c[name] for name in motors], axis=0)
    panels = []
    for surface in SURFACES:
        d = c[f"d_{surface}"]
        near = d < 0.999 * d_max
        if near.sum() < 10:
            continue
        if surface == "wall" and not {"pair_14", "pair_23"} <= set(c):
            raise ValueError(f"{path} has no pair_14 and pair_23 columns for the wall: collect it with motor_pairs")
        y = 100 * (c["pair_14"] - c["pair_23"]) / mean_u if surface == "wall" else mean_u
        panels.append((surface, d[near] / radius, y[near]))
    if not panels:
        nearest = min((float(c[f"d_{s}"].min()) for s in SURFACES if len(data)), default=float("nan"))
        raise ValueError(
            f"{path}: fewer than 10 samples within d_max = {d_max} m of any surface (its nearest is {nearest:.3f} m "
            f"in {len(data)} samples)"
        )
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 4), constrained_layout=True, squeeze=False)
    for ax, (surface, x, y) in zip(axes[0], panels, strict=True):
        edges = np.linspace(x.min(), x.max(), bins + 1)
        which = np.clip(np.digitize(x, edges) - 1, 0, bins - 1)
        binned = []  # (centre, mean, std) of each bin with 3 samples or more
        for b in range(bins):
            sel = which == b
            if sel.sum() >= 3:
                binned.append((x[sel].mean(), y[sel].mean(), y[sel].std()))
        centres, means, stds = np.array(binned, dtype=float).reshape(-1, 3).T
        ax.scatter(x, y, s=2, alpha=0.15, color="tab:blue", label="samples")
        ax.fill_between(centres, means - stds, means + stds, alpha=0.3, color="tab:orange", label="mean +- 1 std")
        ax.plot(centres, means, color="tab:red", lw=2, label="bin mean")
        ax.set_xlabel(f"$d_{{{surface[0]}}}/R$")
        ax.set_ylabel("front - back pair difference (% of mean)" if surface == "wall" else "mean motor command")
        origin = data.metadata.get("env_id") or data.metadata.get("source")  # an imported real flight has no env
        ax.set_title(f"in-{surface} effect ({origin}, {len(np.unique(c['trial']))} trials)")
        ax.legend(loc="best", fontsize=8)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def traces_figure(
    saved: dict,
    configuration: str,
    obstacle: str | None,
    power_trace: dict | None = None,
    control_hz: float = 20.0,
    max_trials: int = 3,
) -> Figure:
    """True against estimated distance over the first test trials of a run, one panel each (Fig. 5).

    ``saved`` holds the run's per-sample ``trial``, ``truth`` and ``median_prediction`` of
    ``configuration`` (its ``.npz``); ``power_trace`` the power model's ``trial`` and ``estimate``.
    Every label names the ``obstacle`` whose distance it is, so a traces.png read alone says what it shows."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    what = f"{obstacle} distance" if obstacle else "distance"
    trials = np.unique(saved["trial"])[:max_trials]
    fig, axes = plt.subplots(
        len(trials), 1, figsize=(9, 0.6 + 2.4 * len(trials)), constrained_layout=True, squeeze=False
    )
    fig.suptitle(f"{what[0].upper()}{what[1:]}: true and estimated on the test trials ({configuration})")
    for ax, trial in zip(axes[:, 0], trials, strict=True):
        rows = saved["trial"] == trial
        t = np.arange(rows.sum()) / control_hz
        ax.plot(t, saved["truth"][rows], "k", lw=1.5, label=f"true {what}")
        ax.plot(
            t, saved["median_prediction"][rows], "tab:blue", lw=1, label=f"DNN ({configuration}, median of members)"
        )
        if power_trace is not None:
            ax.plot(
                t,
                power_trace["estimate"][power_trace["trial"] == trial],
                "tab:red",
                lw=1,
                alpha=0.8,
                label="power model",
            )
        ax.set_ylabel(f"{what} (m)")
        ax.set_title(f"test trial {int(trial)}")
    axes[0, 0].legend(loc="upper right")
    axes[-1, 0].set_xlabel("time (s)")
    return fig
