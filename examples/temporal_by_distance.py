"""The temporal estimator's median estimate and its share of "nothing within d_max" answers, by true
distance, on the test trials of an ``ipe-gym models`` run (the tables of docs/temporal/report.md).

    python examples/temporal_by_distance.py runs/models27

Rows: the DNNs' sinusoid flights and the manoeuvre flights of each surface, split by trial with the
sweep's rule (70 % train, seed 0), as ``ipe-gym models`` splits them. A cell is the median estimate
of that surface's distance (in rotor radii) and the share of rows with P(none) > 0.5.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ipe_gym.data.collection import read_dataset
from ipe_gym.learning.split import split_by_trial
from ipe_gym.learning.temporal import TemporalEstimator
from ipe_gym.learning.temporal_inputs import windowed_data
from ipe_gym.physics.surfaces import SURFACES

BINS = ((1.3, 2.0), (2.0, 3.0), (3.0, 4.0), (4.0, 6.0), (6.0, 8.0))  # d/R
FLIGHTS = (("sinusoid", "{surface}/data.parquet"), ("manoeuvres", "temporal/data/{surface}.parquet"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", type=Path, help="an 'ipe-gym models' output folder")
    args = parser.parse_args()
    estimator = TemporalEstimator.load(args.models / "temporal" / "estimator.pt")
    print("| flights | " + " | ".join(f"{a:g}-{b:g} R" for a, b in BINS) + " |")
    print("| --- |" + " --- |" * len(BINS))
    for kind, pattern in FLIGHTS:
        for k, surface in enumerate(SURFACES):
            dataset = read_dataset(args.models / pattern.format(surface=surface))
            radius = float(dataset.metadata["rotor_radius"])
            data = windowed_data([dataset], estimator.channels)
            _, held = split_by_trial(dataset.columns["trial"], 0.7, 0)
            rows = np.flatnonzero(held)
            estimate = estimator.predict(data.windows(rows, estimator.window), data.references(rows))
            true, read = data.distance[rows, k] / radius, estimate.distance[:, k] / radius
            nothing = estimate.p_none[:, k] > 0.5
            cells = []
            for low, high in BINS:
                inside = (true >= low) & (true < high)
                cells.append(
                    f"{np.median(read[inside]):.1f} R / {100 * nothing[inside].mean():.0f} %" if inside.any() else "-"
                )
            print(f"| {surface} {kind} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
