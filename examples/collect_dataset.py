"""Collect a labelled dataset, fit a baseline, and load the paper's input configurations.

    python examples/collect_dataset.py            # about a minute on 2 cores

Python API end to end: obstacle-free flights give the Gaussian baseline of every channel;
sinusoidal flights toward and away from the ceiling give the dataset; the loader returns the
inputs of I1..I6 (and of the simulation study's averaged inputs) with the true distance and the
trial of every sample, ready for a 70/30 split by trial.
"""

import argparse
from pathlib import Path

import numpy as np

from ipe_gym.data import collect, load_inputs, read_dataset
from ipe_gym.data.baseline_flights import make_baseline
from ipe_gym.data.plots import plot_dataset


def main() -> None:
    out = Path("outputs/example_data")
    baseline = make_baseline("IPECeiling-v0", out / "cf134_baseline.json", trials=2, duration=60.0)
    print(
        f"baseline of {baseline.vehicle}: {len(baseline.channels)} channels, {baseline.provenance['samples']} samples"
    )

    path = collect(
        "IPECeiling-v0",
        out / "ceiling.parquet",
        trajectory="sinusoid",
        trials=6,
        duration=120.0,
        seed=0,
        trajectory_params={"near": 1.3, "far": 6.3, "period": 60.0},
    )
    data = read_dataset(path)
    radius = data.metadata["rotor_radius"]
    print(
        f"{len(data)} samples in {len(np.unique(data.columns['trial']))} trials; "
        f"d_c/R from {data.columns['d_ceiling'].min() / radius:.2f} to {data.columns['d_ceiling'].max() / radius:.2f}"
    )

    for name in ("I1", "I4", "I6", "sim_a_I_H"):
        arrays = load_inputs(path, name, "ceiling", baseline=baseline, window=40, lowpass_hz=2.0)
        print(f"{name:>9}: X {arrays.X.shape}, y {arrays.y.shape}, trials {np.unique(arrays.groups).tolist()}")
        print(f"{'':>11}features: {', '.join(arrays.feature_names)}")

    print(f"wrote {plot_dataset(path, out / 'ceiling.png')}")


if __name__ == "__main__":  # collection runs worker processes
    argparse.ArgumentParser(description=__doc__.split("\n\n")[0]).parse_args()  # --help; no stray arguments
    main()
