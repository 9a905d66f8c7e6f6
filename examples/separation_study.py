"""Why do our input configurations separate so little? A sensitivity study on one dataset.

Trains I1 (alpha only), I4 (+ information) and I5 (+ pseudo-entropy) with and without the 2 Hz
zero-phase pre-filter, and with the wake noise turned up, and prints the median accuracy (eq. (11)
on the run's d_max, the far end of the training sinusoid) and the median over networks of each
network's mean absolute error. The ASO matrix of each setting tells whether the ordering is
significant.

    python examples/separation_study.py --out runs/separation

Defaults are a medium size (10 trials x 120 s, 32 networks, 15 epochs; a few minutes per setting).
"""

import argparse
from pathlib import Path

import numpy as np

from ipe_gym.atomic import write_bytes
from ipe_gym.cli import run_script
from ipe_gym.cli.arguments import COUNT, SEED, positive, whole
from ipe_gym.data.baseline_flights import make_baseline
from ipe_gym.data.collection import collect
from ipe_gym.learning.ensemble import TrainSettings
from ipe_gym.learning.evaluation import evaluate_run
from ipe_gym.learning.sweep import read_errors, read_scores, train_sweep

CONFIGS = ["I1", "I4", "I5"]
PARAMS = {"near": 1.3, "far": 8.0, "period": 60.0}
# name -> (config overrides of the flights, pre-filter cutoff)
# (the study was measured on the ideal preset: the wake alone, at its intensity or four times it)
IDEAL = {"realism": "ideal"}
NOISY = {
    "realism": "ideal",
    "wake": {"base_intensity": 0.04, **{s: {"gain": 0.6} for s in ("ground", "ceiling", "wall")}},
}
SETTINGS = {
    "default (2 Hz pre-filter)": (IDEAL, 2.0),
    "no pre-filter": (IDEAL, None),
    "wake noise x4, 2 Hz pre-filter": (NOISY, 2.0),
    "wake noise x4, no pre-filter": (NOISY, None),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/separation")
    parser.add_argument("--trials", type=whole(2), default=10)
    parser.add_argument("--duration", type=positive, default=120.0)
    parser.add_argument("--networks", type=COUNT, default=32)
    parser.add_argument("--epochs", type=COUNT, default=15)
    parser.add_argument("--seed", type=SEED, default=0)
    args = parser.parse_args()
    out = Path(args.out)
    rows = {}
    for name, (config, lowpass) in SETTINGS.items():
        noisy = "noise" in name
        folder = out / ("noisy" if noisy else "default")
        folder.mkdir(parents=True, exist_ok=True)
        # both keep what a run of these settings flew before and refuse flights of other settings
        # (another --seed, --trials or --duration), which a check for the file alone would have reused
        baseline = folder / "baseline.json"
        make_baseline("IPEGround-v0", baseline, trials=2, duration=30.0, seed=args.seed, config=config)
        data = folder / "data.parquet"
        collect(
            "IPEGround-v0",
            data,
            trajectory="sinusoid",
            trials=args.trials,
            duration=args.duration,
            seed=args.seed,
            config=config,
            trajectory_params=PARAMS,
        )
        run = train_sweep(
            data,
            CONFIGS,
            folder / f"run_lowpass_{lowpass}",
            networks=args.networks,
            baseline=baseline,
            lowpass_hz=lowpass,
            seed=args.seed,
            settings=TrainSettings(epochs=args.epochs),
        )
        report = evaluate_run(run, num_bootstrap=500, seed=args.seed)
        scores, errors = read_scores(run), read_errors(run)
        rows[name] = {c: (100 * float(np.median(scores[c])), 1000 * float(np.median(errors[c]))) for c in CONFIGS}
        rows[name]["aso"] = report["aso"]

    lines = [
        "| setting | "
        + " | ".join(f"{c}: median % (MAE mm)" for c in CONFIGS)
        + " | eps_min I5 vs I1 | eps_min I4 vs I1 |",
        "|" + " --- |" * (len(CONFIGS) + 3),
    ]
    for name, row in rows.items():
        aso = row["aso"]
        lines.append(
            f"| {name} | "
            + " | ".join(f"{row[c][0]:.2f} ({row[c][1]:.1f})" for c in CONFIGS)
            + f" | {aso[2][0]:.2f} | {aso[1][0]:.2f} |"
        )
    table = "\n".join(lines)
    write_bytes(out / "separation.md", (table + "\n").encode())
    print(table)


if __name__ == "__main__":
    run_script(main)
