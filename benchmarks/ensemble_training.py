"""Batched ensemble training against training the same networks one after another, in one run.

    python benchmarks/ensemble_training.py                  # 200 networks, 1 epoch, 10,000 samples
    python benchmarks/ensemble_training.py --networks 50    # quicker
    python benchmarks/ensemble_training.py --reproduce full # also time the full-size sim study (long)

Both sides train the paper's network (3 x 24 ReLU, dropout, MSE, Adam) on the same standardised
data (14 inputs, the width of input configuration I4), for the same epochs and batch size. The
sequential side is an ordinary PyTorch loop: ``nn.Sequential`` of ``nn.Linear``/``nn.ReLU``/
``nn.Dropout``, one network after another. Printed: seconds for each (the batched side the median
of three runs) and their ratio (target: at least 20x), at the default batch size and at 256. Then the wall-clock time of the whole
``ipe-gym reproduce sim-study`` (quick size by default, ``--reproduce full`` for the paper's size).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from ipe_gym.learning import TrainSettings, train_ensemble


def sequential(X: np.ndarray, y: np.ndarray, networks: int, settings: TrainSettings) -> float:
    Xt, yt = torch.from_numpy(X), torch.from_numpy(y)
    Xs, ys = (Xt - Xt.mean(0)) / Xt.std(0), (yt - yt.mean()) / yt.std()
    start = time.perf_counter()
    for seed in range(networks):
        torch.manual_seed(seed)
        layers, width = [], X.shape[1]
        for hidden in settings.hidden:
            layers += [torch.nn.Linear(width, hidden), torch.nn.ReLU(), torch.nn.Dropout(settings.dropout)]
            width = hidden
        net = torch.nn.Sequential(*layers, torch.nn.Linear(width, 1))
        opt = torch.optim.Adam(net.parameters(), lr=settings.learning_rate)
        shuffle = torch.Generator().manual_seed(settings.shuffle_seed)
        for _ in range(settings.epochs):
            order = torch.randperm(len(Xs), generator=shuffle)
            for b in range(0, len(Xs), settings.batch_size):
                index = order[b : b + settings.batch_size]
                loss = ((net(Xs[index])[:, 0] - ys[index]) ** 2).mean()
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
    return time.perf_counter() - start


def batched(X: np.ndarray, y: np.ndarray, networks: int, settings: TrainSettings) -> float:
    start = time.perf_counter()
    train_ensemble(X, y, range(networks), settings, progress=False)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--networks", type=int, default=200)
    parser.add_argument("--samples", type=int, default=10_000)
    parser.add_argument("--epochs", type=int, default=1)
    parser.add_argument(
        "--reproduce",
        choices=["quick", "full", "none"],
        default="quick",
        help="also time the whole sim-study reproduction at this size",
    )
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    X = rng.normal(size=(args.samples, 14)).astype(np.float32)
    y = (0.2 + 0.05 * np.tanh(X[:, 0] - X[:, 1]) + 0.005 * rng.normal(size=args.samples)).astype(np.float32)
    print(
        f"{args.networks} networks, {args.samples} samples, {args.epochs} epoch(s), torch {torch.__version__}, "
        f"{torch.get_num_threads()} threads"
    )
    for batch in (TrainSettings().batch_size, 256):
        settings = TrainSettings(epochs=args.epochs, batch_size=batch)
        t_batched = float(np.median([batched(X, y, args.networks, settings) for _ in range(3)]))  # noisy machine
        t_sequential = sequential(X, y, args.networks, settings)
        print(
            f"batch {batch:>4}: batched {t_batched:7.2f} s, one after another {t_sequential:7.2f} s, "
            f"ratio {t_sequential / t_batched:5.1f}x (target >= 20x)"
        )
    if args.reproduce != "none":
        import tempfile

        from ipe_gym.reproduce import reproduce

        with tempfile.TemporaryDirectory() as folder:
            start = time.perf_counter()
            reproduce("sim-study", folder, quick=args.reproduce == "quick", progress=False)
            print(f"ipe-gym reproduce sim-study ({args.reproduce} size): {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
