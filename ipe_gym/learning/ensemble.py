"""The paper's distance DNN (section III-A), trained as a batched ensemble.

Each network is fully connected: ``hidden`` = (24, 24, 24) ReLU layers, dropout after each, one
output (the distance), mean-squared-error loss. The protocol trains 200 independently initialised
networks per input configuration. Here their weights are stacked, (members, in, out) per layer, and
every step trains them all on the same batch, one Adam step per network. Two engines run it:
``"fused"`` (the default), one compiled kernel per epoch (:mod:`ipe_gym.learning.fused`), and
``"torch"``, one batched forward pass (``torch.baddbmm``), backward pass and Adam step per batch.
Each member's initial weights come from its own generator (its seed); its dropout masks come from
that generator too (torch) or from a counter-based generator keyed by the seed (fused). So a member
trains like the same network trained alone on the same batches with the same masks (a test checks
it to float32 tolerance for both engines).

Inputs and the target are standardised with the training split's mean and standard deviation,
which travel with the weights. Training runs a fixed number of epochs (``TrainSettings.epochs``):
the paper gives no stopping rule, and a fixed budget keeps 200 members comparable. Checkpoints are
``torch.save`` of tensors and plain values only, loaded with ``weights_only=True``.
"""

from __future__ import annotations

import io
import math
import pickle
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from ipe_gym.atomic import atomic_path
from ipe_gym.runs import first_line


@dataclass(frozen=True)
class TrainSettings:
    hidden: tuple[int, ...] = (24, 24, 24)
    dropout: float = 0.1
    epochs: int = 30
    batch_size: int = 256  # the paper gives none; 64 gives the same accuracies (benchmarks/training_engines.py)
    learning_rate: float = 1e-3
    shuffle_seed: int = 0  # batch order, shared by all members
    mask_chunk: int = 8  # torch engine: batches whose dropout masks are drawn at once (larger chunks cost page faults)
    # "fused": one compiled kernel per epoch (ipe_gym.learning.fused); "torch": the autograd loop below,
    # the reference the kernel is tested against. Their dropout masks come from different generators.
    engine: str = "fused"

    def __post_init__(self) -> None:
        if self.engine not in ENGINES:
            raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {self.engine!r}")
        if not 0 <= self.dropout < 1:
            raise ValueError(f"dropout must be in [0, 1), got {self.dropout}")
        if self.batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {self.batch_size}")


ENGINES = ("fused", "torch")


def init_parameters(generator: torch.Generator, sizes: Sequence[int]) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """One network's (weight (in, out), bias (out,)) per layer, uniform in +-1/sqrt(fan_in) (the
    range of torch.nn.Linear's default), drawn from ``generator`` layer by layer."""
    layers = []
    for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True):
        bound = 1.0 / math.sqrt(fan_in)
        weight = (torch.rand(fan_in, fan_out, generator=generator) * 2 - 1) * bound
        bias = (torch.rand(fan_out, generator=generator) * 2 - 1) * bound
        layers.append((weight, bias))
    return layers


def keep_threshold(dropout: float) -> tuple[int, float]:
    """Masks come from 8-bit random chunks v in [-128, 127], kept where v >= the threshold; the
    dropout rate is thereby rounded to a multiple of 1/256 (0.1 -> 26/256 = 0.1016; the paper gives
    no rate). Returns (threshold, exact keep probability)."""
    dropped = int(round(dropout * 256))
    return dropped - 128, 1.0 - dropped / 256


def draw_masks(
    generator: torch.Generator,
    hidden: Sequence[int],
    batches: int,
    batch_size: int,
    dropout: float,
    out: torch.Tensor | None = None,
) -> torch.Tensor:
    """One network's keep-masks for ``batches`` batches, boolean (batches, batch_size, sum(hidden)):
    the hidden layers' units side by side. Random 64-bit words read as eight 8-bit chunks cost far
    less than one random float per mask element, which matters: 200 networks need millions per step.
    ``out`` (int64 words) lets an ensemble draw every member straight into one buffer."""
    threshold, _ = keep_threshold(dropout)
    total = batches * batch_size * sum(hidden)
    words = (total + 7) // 8
    if out is None:
        out = torch.empty(words, dtype=torch.int64)
    torch.randint(-(2**63), 2**63 - 1, (words,), dtype=torch.int64, generator=generator, out=out)
    return (out.view(torch.int8)[:total] >= threshold).view(batches, batch_size, sum(hidden))


def apply_dropout(h: torch.Tensor, mask: torch.Tensor, keep: float) -> torch.Tensor:
    """Inverted dropout: zero the dropped units, scale the kept ones by 1 / keep."""
    return h * mask * (1.0 / keep)


class Ensemble:
    """``len(seeds)`` networks of the same shape; ``predict`` returns every member's estimate."""

    def __init__(self, n_inputs: int, seeds: Sequence[int], settings: TrainSettings = TrainSettings()):
        self.settings, self.seeds, self.n_inputs = settings, [int(s) for s in seeds], n_inputs
        self.sizes = (n_inputs, *settings.hidden, 1)
        self.generators = [torch.Generator().manual_seed(s) for s in self.seeds]
        members = [init_parameters(g, self.sizes) for g in self.generators]
        self.weights = [torch.stack([m[k][0] for m in members]).requires_grad_() for k in range(len(self.sizes) - 1)]
        self.biases = [
            torch.stack([m[k][1] for m in members])[:, None, :].requires_grad_() for k in range(len(self.sizes) - 1)
        ]
        self.x_mean = torch.zeros(n_inputs)
        self.x_std = torch.ones(n_inputs)
        self.y_mean, self.y_std = torch.zeros(()), torch.ones(())

    @property
    def members(self) -> int:
        return len(self.seeds)

    def parameters(self) -> list[torch.Tensor]:
        return [*self.weights, *self.biases]

    def forward(self, x: torch.Tensor, masks: torch.Tensor | None = None) -> torch.Tensor:
        """Standardised inputs (batch, n_inputs) -> standardised estimates (members, batch).
        ``masks`` (members, batch, sum(hidden)) applies dropout: the keep-masks as floats already
        scaled by 1 / keep (see :meth:`scaled_masks`; h * that equals :func:`apply_dropout` exactly)."""
        h = x.expand(self.members, *x.shape)
        start = 0
        for k, width in enumerate(self.settings.hidden):
            h = torch.relu(torch.baddbmm(self.biases[k], h, self.weights[k]))
            if masks is not None:
                h = h * masks[..., start : start + width]
            start += width
        return torch.baddbmm(self.biases[-1], h, self.weights[-1])[..., 0]

    def draw_masks(self, batches: int) -> torch.Tensor:
        """Every member's masks for ``batches`` batches, (members, batches, batch, sum(hidden))."""
        total = batches * self.settings.batch_size * sum(self.settings.hidden)
        words = torch.empty((self.members, (total + 7) // 8), dtype=torch.int64)
        for e, generator in enumerate(self.generators):
            draw_masks(
                generator, self.settings.hidden, batches, self.settings.batch_size, self.settings.dropout, words[e]
            )
        threshold, _ = keep_threshold(self.settings.dropout)
        return (words.view(torch.int8)[:, :total] >= threshold).view(
            self.members, batches, self.settings.batch_size, sum(self.settings.hidden)
        )

    def scaled_masks(self, batches: int) -> torch.Tensor:
        """:meth:`draw_masks` as floats scaled by 1 / keep, converted once for all their batches
        (a boolean mask would be converted again in every layer of every step)."""
        _, keep = keep_threshold(self.settings.dropout)
        return self.draw_masks(batches).to(torch.float32).mul_(1.0 / keep)

    def predict(self, X: np.ndarray, chunk: int = 1024) -> np.ndarray:
        """Distances (members, samples) in the target's units, without dropout. Rows go through in
        chunks: at 200 members a chunk of 65,536 rows made 1.3 GB activations and ran slower
        than chunks of 1024 (about 5x here), whose activations fit the L3 cache."""
        X = torch.as_tensor(np.asarray(X, dtype=np.float32))
        if X.ndim != 2 or X.shape[1] != self.n_inputs:
            raise ValueError(f"inputs must be (samples, {self.n_inputs}), got {tuple(X.shape)}")
        out = []
        with torch.no_grad():
            for start in range(0, len(X), chunk):
                z = (X[start : start + chunk] - self.x_mean) / self.x_std
                out.append(self.forward(z) * self.y_std + self.y_mean)
        return torch.cat(out, dim=1).numpy() if out else np.zeros((self.members, 0), np.float32)

    def state(self) -> dict[str, Any]:
        return {
            "weights": [w.detach().clone() for w in self.weights],
            "biases": [b.detach().clone() for b in self.biases],
            "x_mean": self.x_mean,
            "x_std": self.x_std,
            "y_mean": self.y_mean,
            "y_std": self.y_std,
            "seeds": list(self.seeds),
            "n_inputs": self.n_inputs,
            "settings": asdict(self.settings),
        }

    def save(self, path: str | Path, **meta: Any) -> Path:
        path = Path(path)
        with atomic_path(path) as tmp:
            torch.save({**self.state(), "meta": meta}, tmp)
        return path

    def checkpoint_bytes(self, **meta: Any) -> bytes:
        """What :meth:`save` writes, as bytes (for a unit computed elsewhere and written by the parent)."""
        buffer = io.BytesIO()
        torch.save({**self.state(), "meta": meta}, buffer)
        return buffer.getvalue()

    @classmethod
    def load(cls, path: str | Path) -> tuple[Ensemble, dict[str, Any]]:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"checkpoint {path} does not exist")
        try:
            saved = torch.load(path, weights_only=True)
            settings = dict(saved["settings"])
            settings["hidden"] = tuple(settings["hidden"])
            ensemble = cls(saved["n_inputs"], saved["seeds"], TrainSettings(**settings))
            with torch.no_grad():
                for mine, theirs in zip(ensemble.parameters(), [*saved["weights"], *saved["biases"]], strict=True):
                    mine.copy_(theirs)
            for key in ("x_mean", "x_std", "y_mean", "y_std"):
                setattr(ensemble, key, saved[key])
        # torch reports a truncated zip as RuntimeError, a foreign pickle as UnpicklingError
        except (RuntimeError, EOFError, OSError, KeyError, TypeError, ValueError, pickle.UnpicklingError) as exc:
            raise ValueError(
                f"checkpoint {path} is corrupt or not an ipe-gym ensemble ({first_line(exc)}); delete it, train again"
            ) from None
        return ensemble, saved.get("meta", {})


def _batches(n: int, settings: TrainSettings, generator: torch.Generator) -> Iterator[list[torch.Tensor]]:
    """Per epoch, the chunks of batches: (chunk index range, list of sample-index tensors)."""
    size = settings.batch_size
    n_batches = math.ceil(n / size)
    order = torch.randperm(n, generator=generator)
    for start in range(0, n_batches, settings.mask_chunk):
        stop = min(start + settings.mask_chunk, n_batches)
        yield [order[b * size : (b + 1) * size] for b in range(start, stop)]


def train_ensemble(
    X: np.ndarray, y: np.ndarray, seeds: Sequence[int], settings: TrainSettings = TrainSettings(), progress: bool = True
) -> Ensemble:
    """Train one network per seed on (X (samples, inputs), y (samples,)), all in one batched loop."""
    X, y = np.asarray(X, dtype=np.float32), np.asarray(y, dtype=np.float32)
    if X.ndim != 2 or y.shape != (X.shape[0],) or X.shape[0] == 0:
        raise ValueError(f"need X (samples, inputs) and y (samples,), got {X.shape} and {y.shape}")
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(y))):
        raise ValueError("training data must be finite")
    ensemble = Ensemble(X.shape[1], seeds, settings)
    Xt, yt = torch.from_numpy(X), torch.from_numpy(y)
    ensemble.x_mean, ensemble.x_std = Xt.mean(0), Xt.std(0).clamp_min(1e-8)
    ensemble.y_mean, ensemble.y_std = yt.mean(), yt.std().clamp_min(1e-8)
    Xs, ys = (Xt - ensemble.x_mean) / ensemble.x_std, (yt - ensemble.y_mean) / ensemble.y_std
    shuffle = torch.Generator().manual_seed(settings.shuffle_seed)
    epochs = tqdm(
        range(settings.epochs), desc=f"training {ensemble.members} networks", unit="epoch", disable=not progress
    )
    if settings.engine == "fused":
        _train_fused(ensemble, Xs.numpy(), ys.numpy(), shuffle, epochs)
    else:
        _train_torch(ensemble, Xs, ys, shuffle, epochs)
    return ensemble


def _train_torch(
    ensemble: Ensemble, Xs: torch.Tensor, ys: torch.Tensor, shuffle: torch.Generator, epochs: Iterable[int]
) -> None:
    settings = ensemble.settings
    optimizer = torch.optim.Adam(ensemble.parameters(), lr=settings.learning_rate)
    for _ in epochs:
        for chunk in _batches(len(Xs), settings, shuffle):
            masks = ensemble.scaled_masks(len(chunk))
            for c, index in enumerate(chunk):
                prediction = ensemble.forward(Xs[index], masks[:, c, : len(index)])
                # the sum over members of each member's mean loss: each gets its own gradient
                loss = ((prediction - ys[index]) ** 2).mean(dim=1).sum()
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                optimizer.step()


def pack_parameters(ensemble: Ensemble) -> np.ndarray:
    """Every member's parameters in one row, (members, P) float32: per layer its weight (in, out)
    row-major, then its bias: the layout of :func:`ipe_gym.learning.fused.train_epoch`."""
    parts = []
    for weight, bias in zip(ensemble.weights, ensemble.biases, strict=True):
        parts += [weight.detach().reshape(ensemble.members, -1), bias.detach().reshape(ensemble.members, -1)]
    return np.ascontiguousarray(torch.cat(parts, dim=1).numpy(), dtype=np.float32)


def unpack_parameters(ensemble: Ensemble, params: np.ndarray) -> None:
    """Write rows laid out as :func:`pack_parameters` makes them back into the ensemble's tensors."""
    flat, start = torch.from_numpy(params), 0
    with torch.no_grad():
        for tensor in [t for pair in zip(ensemble.weights, ensemble.biases, strict=True) for t in pair]:
            size = tensor[0].numel()
            tensor.copy_(flat[:, start : start + size].reshape(tensor.shape))
            start += size


def _train_fused(
    ensemble: Ensemble, Xs: np.ndarray, ys: np.ndarray, shuffle: torch.Generator, epochs: Iterable[int]
) -> None:
    from ipe_gym.learning import fused  # compiled on first use

    settings = ensemble.settings
    params = pack_parameters(ensemble)
    moment1, moment2 = np.zeros_like(params), np.zeros_like(params)
    keys = np.array([fused.member_key(s) for s in ensemble.seeds], dtype=np.uint64)
    sizes = np.array(ensemble.sizes, dtype=np.int64)
    dropped = int(round(settings.dropout * 256))
    n, size = len(Xs), settings.batch_size
    n_batches = math.ceil(n / size)
    lengths = np.full(n_batches, size, dtype=np.int64)
    lengths[-1] = n - (n_batches - 1) * size
    fused.use_threads(torch.get_num_threads())  # torch's budget: one per core here, one in a Ray worker of one CPU
    steps = 0
    for _ in epochs:
        order = torch.randperm(n, generator=shuffle).numpy()  # the torch engine's batches, in its order
        # the last batch padded, cyclically (n may be under half a batch); the padding is unused
        rows = np.resize(order, n_batches * size)
        fused.train_epoch(
            np.ascontiguousarray(Xs[rows].reshape(n_batches, size, -1).transpose(0, 2, 1)),
            ys[rows].reshape(n_batches, size),
            lengths,
            keys,
            steps,
            params,
            moment1,
            moment2,
            sizes,
            dropped,
            settings.learning_rate,
            0.9,
            0.999,
            1e-8,
        )
        steps += n_batches
    unpack_parameters(ensemble, params)
