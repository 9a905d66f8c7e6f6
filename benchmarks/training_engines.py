"""Do the training engines and batch sizes give the same accuracies? One configuration, in one run.

    python benchmarks/training_engines.py --data runs/ground/data.parquet   # a reproduce run's flights
    python benchmarks/training_engines.py                                   # flies its own (full size)

    python benchmarks/training_engines.py --data ... --variants fused-256,fused-512,fused-1024

Trains one input configuration (default I3, which needs no baseline) with 200 networks for 30
epochs once per variant on the same split. A variant is ENGINE-BATCH; the default three are the
torch engine at batch 64 (the only path before issue 16), the fused engine at batch 64, and the
fused engine at batch 256. Printed per variant: the training time, the median and IQR of the
members' accuracies (eq. (11)) and their median MAE; then ASO both ways for each variant against
the one before it in the list (by default torch-64 against fused-64, the same algorithm with other
dropout masks, and fused-64 against fused-256: the paper gives no batch size). eps_min above 0.2
both ways means neither variant dominates the other (the threshold of Ulmer et al. 2022 for
"almost stochastically dominates").
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from ipe_gym.data.collection import collect
from ipe_gym.learning import TrainSettings
from ipe_gym.learning.ensemble import ENGINES
from ipe_gym.learning.sweep import read_errors, read_scores, train_sweep
from ipe_gym.reproduce import STUDIES
from ipe_gym.stats.aso import aso

DEFAULT_VARIANTS = "torch-64,fused-64,fused-256"


def parse_variants(text: str) -> dict[str, tuple[str, int]]:
    """'fused-256,torch-64' -> {name: (engine, batch)}; a bad entry is a usage error naming it."""
    variants = {}
    for name in (part.strip() for part in text.split(",") if part.strip()):
        engine, _, batch = name.rpartition("-")
        if engine not in ENGINES or not batch.isdigit() or int(batch) < 1:
            raise argparse.ArgumentTypeError(
                f"variant {name!r} is not ENGINE-BATCH with ENGINE one of {', '.join(ENGINES)} and BATCH >= 1"
            )
        variants[name] = (engine, int(batch))
    if len(variants) < 2:
        raise argparse.ArgumentTypeError(f"give at least two distinct variants to compare, got {text!r}")
    return variants


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, help="a dataset to train on (default: fly the ground study's flights)")
    parser.add_argument("--work", type=Path, default=Path("build/training_engines"), help="where runs are written")
    parser.add_argument("--configuration", default="I3")
    parser.add_argument(
        "--variants",
        type=parse_variants,
        default=parse_variants(DEFAULT_VARIANTS),
        help=f"ENGINE-BATCH list, each compared with the one before it (default {DEFAULT_VARIANTS})",
    )
    parser.add_argument("--networks", type=int, default=200)
    parser.add_argument("--epochs", type=int, default=30)
    parser.add_argument("--trials", type=int, default=20, help="flights to fly when --data is not given")
    parser.add_argument("--duration", type=float, default=300.0, help="seconds per flight when --data is not given")
    args = parser.parse_args()
    data = args.data
    if data is None:
        study = STUDIES["ground"]
        data = collect(
            study.env,
            args.work / "data.parquet",
            trials=args.trials,
            duration=args.duration,
            trajectory_params=study.trajectory_params,
        )
    scores, errors = {}, {}
    for name, (engine, batch) in args.variants.items():
        settings = TrainSettings(epochs=args.epochs, batch_size=batch, engine=engine)
        start = time.perf_counter()
        run = train_sweep(
            data, [args.configuration], args.work / name, networks=args.networks, settings=settings, progress=False
        )
        elapsed = time.perf_counter() - start
        scores[name] = 100 * read_scores(run)[args.configuration]
        errors[name] = 1000 * read_errors(run)[args.configuration]
        q1, median, q3 = np.percentile(scores[name], [25, 50, 75])
        print(
            f"{name:>9}: {elapsed:6.1f} s (a resumed run is not trained again), accuracy median {median:.2f} %, "
            f"IQR {q3 - q1:.2f}, MAE median {np.median(errors[name]):.1f} mm"
        )
    names = list(args.variants)
    for b, a in zip(names[:-1], names[1:], strict=True):
        forward, backward = aso(scores[a], scores[b], seed=0), aso(scores[b], scores[a], seed=0)
        verdict = "neither dominates" if min(forward, backward) > 0.2 else "one dominates"
        print(f"ASO {a} over {b}: eps_min {forward:.3f}; {b} over {a}: {backward:.3f} ({verdict})")


if __name__ == "__main__":
    from ipe_gym.cli import run_script

    run_script(main)
