"""Batched ensemble training against training the same networks one after another, in one run.

    python benchmarks/ensemble_training.py                  # 200 networks, 1 epoch, 10,000 samples
    python benchmarks/ensemble_training.py --networks 50    # quicker
    python benchmarks/ensemble_training.py --reproduce full # also time the full-size sim study (long)
    python benchmarks/ensemble_training.py --against 178bdfa --reproduce none  # this kernel against that revision's

Every side trains the paper's network (3 x 24 ReLU, dropout, MSE, Adam) on the same standardised
data (14 inputs, the width of input configuration I4), for the same epochs and batch size:
- one after another: an ordinary PyTorch loop, ``nn.Sequential`` of ``nn.Linear``/``nn.ReLU``/
  ``nn.Dropout``, one network after another;
- the torch engine (``TrainSettings(engine="torch")``, the batched autograd loop that was the only
  one before issue 16);
- the fused engine (the default: one compiled kernel per epoch, ``ipe_gym.learning.fused``).

Printed, at batch 64 and 256 (the default): seconds for each (the engines the median of three
runs), each engine's ratio to one after another (issue 16's targets: the fused engine >= 50x at
batch 64, >= 20x at 256), and each engine's arithmetic rate (6 x weights x samples x networks
FLOP per epoch) against the machine's float32 GEMM rate measured in this run (a 2048 x 2048
``torch.matmul`` on every thread; target >= 20 %). Then the wall-clock time of the whole
``ipe-gym reproduce sim-study`` (quick size by default, ``--reproduce full`` for the paper's size).
With ``--against REV``, first the fused kernel's epoch alone (``fused.train_epoch``, batch 256)
against the kernel of git revision REV, alternated in this process, and the ratio of the medians.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from types import ModuleType

import numpy as np
import torch
from revisions import module_at

from ipe_gym.cli.arguments import COUNT
from ipe_gym.learning import TrainSettings, fused, train_ensemble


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


def epoch_seconds(kernel: ModuleType, X: np.ndarray, y: np.ndarray, networks: int, batch: int) -> float:
    """One epoch of ``kernel.train_epoch`` on these rows, from the same initial parameters."""
    settings = TrainSettings(batch_size=batch)
    sizes = np.array((X.shape[1], *settings.hidden, 1), np.int64)
    n_params = int(sum(sizes[k] * sizes[k + 1] + sizes[k + 1] for k in range(len(sizes) - 1)))
    n_batches = len(X) // batch
    Xb = np.ascontiguousarray(X[: n_batches * batch].reshape(n_batches, batch, -1).transpose(0, 2, 1))
    yb = np.ascontiguousarray(y[: n_batches * batch].reshape(n_batches, batch))
    params = (np.random.default_rng(1).normal(size=(networks, n_params)) * 0.2).astype(np.float32)
    moment1, moment2 = np.zeros_like(params), np.zeros_like(params)
    keys = np.array([kernel.member_key(s) for s in range(networks)], np.uint64)
    lengths = np.full(n_batches, batch, np.int64)
    start = time.perf_counter()
    kernel.train_epoch(Xb, yb, lengths, keys, 0, params, moment1, moment2, sizes, 26, 1e-3, 0.9, 0.999, 1e-8)
    return time.perf_counter() - start


def against(revision: str, X: np.ndarray, y: np.ndarray, networks: int, rounds: int = 7) -> None:
    with tempfile.TemporaryDirectory() as folder:
        kernels = {"this tree": fused, revision: module_at(revision, "ipe_gym/learning/fused.py", Path(folder))}
        times: dict[str, list[float]] = {name: [] for name in kernels}
        for kernel in kernels.values():
            epoch_seconds(kernel, X[:512], y[:512], 2, 256)  # compile
        for _ in range(rounds):  # alternated, so a drift of the machine's speed hits both alike
            for name, kernel in kernels.items():
                times[name].append(epoch_seconds(kernel, X, y, networks, 256))
    medians = {name: float(np.median(t)) for name, t in times.items()}
    print(f"fused.train_epoch, {networks} networks, {len(X)} samples, batch 256, median of {rounds}:")
    for name, seconds in medians.items():
        print(f"  {name:>10}: {seconds:6.3f} s")
    print(f"  {revision} / this tree: {medians[revision] / medians['this tree']:.2f}x")


def gemm_rate(size: int = 2048, repeats: int = 5) -> float:
    """FLOP/s of a float32 matrix product on every thread torch uses, the median of ``repeats``."""
    a, b = torch.randn(size, size), torch.randn(size, size)
    a @ b  # warm up the BLAS threads
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        a @ b
        times.append(time.perf_counter() - start)
    return 2 * size**3 / float(np.median(times))


def training_flop(n_inputs: int, hidden: tuple[int, ...], samples: int, networks: int, epochs: int) -> float:
    """6 FLOP per weight per sample (forward 2, backward 4), the usual count for a dense network."""
    sizes = (n_inputs, *hidden, 1)
    weights = sum(a * b for a, b in zip(sizes[:-1], sizes[1:], strict=True))
    return 6.0 * weights * samples * networks * epochs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--networks", type=COUNT, default=200)
    parser.add_argument("--samples", type=COUNT, default=10_000)
    parser.add_argument("--epochs", type=COUNT, default=1)
    parser.add_argument(
        "--reproduce",
        choices=["quick", "full", "none"],
        default="quick",
        help="also time the whole sim-study reproduction at this size",
    )
    parser.add_argument("--against", metavar="REV", help="first time the fused kernel against git revision REV's")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    X = rng.normal(size=(args.samples, 14)).astype(np.float32)
    y = (0.2 + 0.05 * np.tanh(X[:, 0] - X[:, 1]) + 0.005 * rng.normal(size=args.samples)).astype(np.float32)
    print(
        f"{args.networks} networks, {args.samples} samples, {args.epochs} epoch(s), torch {torch.__version__}, "
        f"{torch.get_num_threads()} threads"
    )
    if args.against:
        against(args.against, X, y, args.networks)
    train_ensemble(X[:256], y[:256], range(2), TrainSettings(epochs=1), progress=False)  # compile the kernel
    gemm = gemm_rate()
    print(f"float32 GEMM (2048 x 2048, torch): {gemm / 1e9:.0f} GFLOP/s")
    flop = training_flop(X.shape[1], TrainSettings().hidden, args.samples, args.networks, args.epochs)
    for batch, target in ((64, 50), (256, 20)):  # issue 16's targets; 256 is the default since
        t_sequential = sequential(X, y, args.networks, TrainSettings(epochs=args.epochs, batch_size=batch))
        print(f"batch {batch:>4}: one after another {t_sequential:7.2f} s")
        for engine in ("torch", "fused"):
            settings = TrainSettings(epochs=args.epochs, batch_size=batch, engine=engine)
            t_batched = float(np.median([batched(X, y, args.networks, settings) for _ in range(3)]))  # noisy machine
            note = f" (target >= {target}x)" if engine == "fused" else ""
            print(
                f"  {engine:>5} engine {t_batched:7.2f} s, ratio {t_sequential / t_batched:5.1f}x{note}, "
                f"{flop / t_batched / 1e9:5.1f} GFLOP/s = {100 * flop / t_batched / gemm:4.1f} % of the GEMM rate"
                + (" (target >= 20 %)" if engine == "fused" else "")
            )
    if args.reproduce != "none":
        import tempfile

        from ipe_gym.reproduce import reproduce

        with tempfile.TemporaryDirectory() as folder:
            start = time.perf_counter()
            reproduce("sim-study", folder, quick=args.reproduce == "quick", progress=False)
            print(f"ipe-gym reproduce sim-study ({args.reproduce} size): {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    from ipe_gym.cli import run_script

    run_script(main)
