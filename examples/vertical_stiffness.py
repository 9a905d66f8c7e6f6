"""How well the dither's vertical stiffness tells a ground, a ceiling and free air apart, in one
estimator window: the table of docs/temporal/report.md, "What the procedural collisions hit".

    python examples/vertical_stiffness.py runs/models40

Near a ground the rotors' thrust grows as the vehicle descends, and near a ceiling as it climbs,
so the mean motor command falls with height less steeply near a ground than in free air, and more
steeply below a ceiling. This script measures that slope where an estimator would: in each 3 s
window (the temporal estimator's) of the temporal estimator's manoeuvre flights
(``<models>/temporal/data/{ground,ceiling}.parquet``, which dither by 1 cm at 0.5 Hz), it fits the
mean command against the height the flight stack's estimated vertical velocity integrates to, with
a linear trend in time. Then it prints the slopes' quartiles per surface and distance, and how
well one window's slope separates two classes: the probability that a window of the first class
has the smaller slope (the area under the ROC curve; 0.5 is chance, 1 perfect).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

WINDOW_S = 3.0  # s, the temporal estimator's window
STEP_S = 0.5  # s between the windows' starts
FREE_R = 8.0  # rotor radii: beyond this from both vertical surfaces a window counts as free air
BANDS = ((1.5, 2.5), (2.5, 4.0))  # rotor radii


def window_slopes(
    command: np.ndarray, vertical_velocity: np.ndarray, trial: np.ndarray, dt: float, window: int, step: int
) -> tuple[np.ndarray, np.ndarray]:
    """Per window of ``window`` rows (starting every ``step`` rows, within each trial): the slope of
    ``command`` against the height ``vertical_velocity`` (m/s) integrates to (1/m), fitted with an
    intercept and a linear trend in time, and the index of the window's last row."""
    slopes, ends = [], []
    for value in np.unique(trial):
        rows = np.flatnonzero(trial == value)
        height = np.cumsum(vertical_velocity[rows]) * dt
        time = np.arange(len(rows)) * dt
        for start in range(0, len(rows) - window + 1, step):
            part = slice(start, start + window)
            design = np.column_stack(
                [np.ones(window), time[part] - time[part].mean(), height[part] - height[part].mean()]
            )
            coefficients, *_ = np.linalg.lstsq(design, command[rows][part], rcond=None)
            slopes.append(coefficients[2])
            ends.append(rows[start + window - 1])
    return np.array(slopes), np.array(ends, dtype=np.int64)


def separation(lower: np.ndarray, higher: np.ndarray) -> float:
    """P(a value of ``lower`` < a value of ``higher``), ties counting half: the ROC curve's area."""
    from scipy.stats import mannwhitneyu

    return float(mannwhitneyu(higher, lower).statistic / (len(lower) * len(higher)))


def main() -> None:
    from ipe_gym.data.collection import read_dataset

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("models", help="an 'ipe-gym models' folder with a temporal estimator's flights")
    args = parser.parse_args()
    folder = Path(args.models) / "temporal" / "data"
    slopes, near = {}, {}
    for surface in ("ground", "ceiling"):
        path = folder / f"{surface}.parquet"
        if not path.is_file():
            parser.error(f"{path} not found: train the temporal estimator with 'ipe-gym models' first")
        data = read_dataset(path)
        c, radius = data.columns, float(data.metadata["rotor_radius"])
        dt = 1.0 / float(data.metadata["control_frequency"])
        command = np.mean([c[f"motor_{k}"] for k in range(1, 5)], axis=0)
        s, end = window_slopes(command, c["vel_up"], c["trial"], dt, round(WINDOW_S / dt), round(STEP_S / dt))
        slopes[surface], near[surface] = s, (c["d_ground"][end] / radius, c["d_ceiling"][end] / radius)
    print("| flights | window's end | windows | slope, median (1/m) | quartiles (1/m) |")
    print("| --- | --- | ---: | ---: | --- |")
    free = {}
    for surface in ("ground", "ceiling"):
        ground, ceiling = near[surface]
        free[surface] = slopes[surface][(ground > FREE_R) & (ceiling > FREE_R)]
        own, other = (ground, ceiling) if surface == "ground" else (ceiling, ground)
        for label, chosen in [
            (f"free air (both beyond {FREE_R:g} R)", (ground > FREE_R) & (ceiling > FREE_R)),
            *((f"{surface} {low:g}-{high:g} R", (own >= low) & (own < high) & (other > FREE_R)) for low, high in BANDS),
        ]:
            s = slopes[surface][chosen]
            q1, q3 = np.percentile(s, [25, 75])
            print(f"| {surface} manoeuvres | {label} | {len(s)} | {np.median(s):+.3f} | [{q1:+.3f}, {q3:+.3f}] |")
    print()
    print("| distance | ceiling below free air | ground above free air | ground above ceiling |")
    print("| --- | ---: | ---: | ---: |")
    for low, high in BANDS:
        g_ground, g_ceiling = near["ground"]
        c_ground, c_ceiling = near["ceiling"]
        ground = slopes["ground"][(g_ground >= low) & (g_ground < high) & (g_ceiling > FREE_R)]
        ceiling = slopes["ceiling"][(c_ceiling >= low) & (c_ceiling < high) & (c_ground > FREE_R)]
        print(
            f"| {low:g}-{high:g} R | {separation(ceiling, free['ceiling']):.2f} | "
            f"{separation(free['ground'], ground):.2f} | {separation(ceiling, ground):.2f} |"
        )


if __name__ == "__main__":
    main()
