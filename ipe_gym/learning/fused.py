"""The batched ensemble's training step as one compiled kernel per epoch (the default engine).

:mod:`ipe_gym.learning.ensemble` describes the networks and their training; this module runs it.
The networks are tiny (3 x 24 units over at most 14 inputs), so in PyTorch a step's time went to
memory-bound passes over (members, batch, 24) tensors and to the dispatch of some forty operations,
not to arithmetic. Here every member's whole step (forward, dropout, backward, Adam) runs in one
loop that keeps its weights, Adam moments and activations in the core's cache, members are spread
over the cores (``prange``), and one call trains a whole epoch: no Python per step.

The arithmetic is the same as the PyTorch engine's, in float32: inverted dropout after each hidden
ReLU, each member's own mean squared error over the batch, and ``torch.optim.Adam``'s update with
its default betas and epsilon (a test checks several steps against autograd and torch's Adam given
the same masks). What differs is where the dropout masks come from: each is drawn in the kernel
from a counter-based generator (splitmix64 of the member's key, the step number and the word), so
no mask is ever stored and no member waits for another's random stream. The kept fraction is the
PyTorch engine's (the rate rounded to a multiple of 1/256, see
:func:`ipe_gym.learning.ensemble.keep_threshold`).
"""

from __future__ import annotations

import numba
import numpy as np
from numba import prange

from ipe_gym.kernels import kernel

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


@kernel(inline="always")
def _splitmix64(x: np.uint64) -> np.uint64:
    # SplitMix64 (Steele, Lea and Flood 2014): a bijective mix that passes BigCrush fed a counter
    z = x + _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@kernel
def _member_key(seed: np.uint64) -> np.uint64:
    return _splitmix64(seed ^ np.uint64(0x5EED5EED5EED5EED))


def member_key(seed: int) -> np.uint64:
    """The mask generator's key of the member with this seed (a uint64: a Python int above 2**63
    would not pass into compiled code)."""
    return np.uint64(_member_key(np.uint64(seed)))


@kernel(inline="always")
def _draw_words(key: np.uint64, step: int, words: np.ndarray) -> None:
    # the step's random words; read as bytes (little-endian, as on x86 and ARM), byte k of word w is draw 8 w + k, and
    # a unit is kept when its draw (0..255) is at least the dropped count
    counter = np.uint64(key) + np.uint64(step) * np.uint64(0x100000000)  # uint64 whatever the caller's int type
    for w in range(words.shape[0]):
        words[w] = _splitmix64(counter + np.uint64(w))


@kernel(inline="always")
def _tile(params: np.ndarray, m: int, g: int, stride: int) -> tuple:
    # member m's 4 x 4 weights from parameter g on: four inputs (rows, ``stride`` apart) by four units
    a, b, c, d = g, g + stride, g + 2 * stride, g + 3 * stride
    return (
        params[m, a], params[m, a + 1], params[m, a + 2], params[m, a + 3],
        params[m, b], params[m, b + 1], params[m, b + 2], params[m, b + 3],
        params[m, c], params[m, c + 1], params[m, c + 2], params[m, c + 3],
        params[m, d], params[m, d + 1], params[m, d + 2], params[m, d + 3],
    )  # fmt: skip


def keep_masks(key: int, step: int, rows: int, width: int, dropped: int) -> np.ndarray:
    """The masks the kernel draws for one member's step ``step`` (counted from 1) of a batch of
    ``rows`` rows: (rows, width) bool, the hidden layers' units side by side. A shorter last batch
    uses the first rows of the full batch's masks. For tests and for anyone checking a member."""
    words = np.empty((rows * width + 7) // 8, np.uint64)
    _draw_words(np.uint64(key), step, words)
    draws = words.view(np.uint8)[: rows * width]
    return (draws >= dropped).reshape(width, rows).T.copy()  # drawn unit-major, as the kernel lays them out


def use_threads(threads: int) -> None:
    """Run :func:`train_epoch` on ``threads`` threads (at most numba's, one per core by default)."""
    numba.set_num_threads(max(1, min(int(numba.config.NUMBA_NUM_THREADS), threads)))  # type: ignore[attr-defined]


@kernel(parallel=True, fastmath=True)
def train_epoch(
    batches_x: np.ndarray,  # (batches, inputs, batch) float32, standardised, unit-major; rows past a length unused
    batches_y: np.ndarray,  # (batches, batch) float32, standardised
    lengths: np.ndarray,  # (batches,) int64, rows in each batch
    keys: np.ndarray,  # (members,) uint64, from member_key
    first_step: int,  # Adam steps taken before this epoch
    params: np.ndarray,  # (members, P) float32: per layer, weight (in, out) row-major then bias (out,)
    moment1: np.ndarray,  # (members, P) float32, Adam's first moment
    moment2: np.ndarray,  # (members, P) float32, Adam's second moment
    sizes: np.ndarray,  # (layers + 1,) int64: inputs, hidden widths..., 1
    dropped: int,  # dropout: a unit is dropped when its 8-bit draw is below this (0..255)
    learning_rate: float,
    beta1: float,
    beta2: float,
    eps: float,
) -> None:
    """Train every member on every batch in order, one Adam step per batch; updates in place.

    Activations are unit-major (unit, row), so every inner loop runs along the batch's rows,
    contiguous and as long as the batch. The forward pass and the gradient passed to the layer
    below work in tiles of four units by four: sixteen weights read once per tile, and per row four
    loads of one side and four loads and stores of the other's sums feed sixteen multiply-adds;
    widths that four does not divide finish in remainder loops. Hot loops index arrays directly: a
    view made per unit would cost two atomic reference-count updates."""
    members, n_params = params.shape
    n_batches, n_inputs, batch = batches_x.shape
    layers = sizes.shape[0] - 1
    if sizes[0] != n_inputs or sizes[layers] != 1 or batches_y.shape != (n_batches, batch):
        raise ValueError("batches do not match the layer sizes")
    if lengths.shape[0] != n_batches or keys.shape[0] != members or moment1.shape != params.shape:
        raise ValueError("lengths, keys or moments do not match the batches or the parameters")
    offsets = np.zeros(layers + 1, np.int64)  # where each layer's weights start; its bias follows them
    unit_start = np.zeros(layers + 2, np.int64)  # where each layer's input units start in acts
    unit_start[1] = n_inputs
    for k in range(layers):
        offsets[k + 1] = offsets[k] + sizes[k] * sizes[k + 1] + sizes[k + 1]
        unit_start[k + 2] = unit_start[k + 1] + sizes[k + 1]
    if offsets[layers] != n_params:
        raise ValueError("parameters do not match the layer sizes")
    for b in range(n_batches):
        if not 1 <= lengths[b] <= batch:
            raise ValueError("a batch length is out of range")
    hidden = unit_start[layers] - n_inputs  # units of the hidden layers, which dropout applies to
    widest = 1
    for k in range(1, layers):
        widest = max(widest, sizes[k])
    keep_scale = np.float32(256.0 / (256 - dropped))
    lr, b1, b2, epsilon = np.float32(learning_rate), np.float32(beta1), np.float32(beta2), np.float32(eps)
    one, zero = np.float32(1.0), np.float32(0.0)
    for m in prange(members):
        grad = np.empty(n_params, np.float32)
        acts = np.empty((unit_start[layers + 1], batch), np.float32)  # inputs, then every layer's output
        words = np.empty((hidden * batch + 7) // 8, np.uint64)
        draws = words.view(np.uint8)
        delta = np.empty((widest, batch), np.float32)
        delta_below = np.empty((widest, batch), np.float32)
        for b in range(n_batches):
            n = lengths[b]
            step = first_step + b + 1
            _draw_words(keys[m], step, words)
            for i in range(n_inputs):
                for r in range(n):
                    acts[i, r] = batches_x[b, i, r]
            # forward; a hidden unit's output is ReLU, then inverted dropout
            for k in range(layers):
                fan_in, fan_out, w0 = sizes[k], sizes[k + 1], offsets[k]
                below, here = unit_start[k], unit_start[k + 1]
                # four outputs at a time over four inputs at a time: per row, four input loads and four
                # sums' loads and stores feed sixteen FMAs
                for j0 in range(0, fan_out - fan_out % 4, 4):
                    for q in range(4):
                        bias = params[m, w0 + fan_in * fan_out + j0 + q]
                        for r in range(n):
                            acts[here + j0 + q, r] = bias
                    for i in range(0, fan_in - 3, 4):
                        (w00, w01, w02, w03, w10, w11, w12, w13, w20, w21, w22, w23, w30, w31, w32, w33) = _tile(
                            params, m, w0 + i * fan_out + j0, fan_out
                        )
                        for r in range(n):
                            x0 = acts[below + i, r]
                            x1 = acts[below + i + 1, r]
                            x2 = acts[below + i + 2, r]
                            x3 = acts[below + i + 3, r]
                            acts[here + j0, r] += w00 * x0 + w10 * x1 + w20 * x2 + w30 * x3
                            acts[here + j0 + 1, r] += w01 * x0 + w11 * x1 + w21 * x2 + w31 * x3
                            acts[here + j0 + 2, r] += w02 * x0 + w12 * x1 + w22 * x2 + w32 * x3
                            acts[here + j0 + 3, r] += w03 * x0 + w13 * x1 + w23 * x2 + w33 * x3
                    for i in range(fan_in - fan_in % 4, fan_in):
                        g = w0 + i * fan_out + j0
                        wa, wb, wc, wd = params[m, g], params[m, g + 1], params[m, g + 2], params[m, g + 3]
                        for r in range(n):
                            x = acts[below + i, r]
                            acts[here + j0, r] += wa * x
                            acts[here + j0 + 1, r] += wb * x
                            acts[here + j0 + 2, r] += wc * x
                            acts[here + j0 + 3, r] += wd * x
                for j in range(fan_out - fan_out % 4, fan_out):
                    bias = params[m, w0 + fan_in * fan_out + j]
                    for r in range(n):
                        acts[here + j, r] = bias
                    for i in range(0, fan_in - 3, 4):
                        wa = params[m, w0 + i * fan_out + j]
                        wb = params[m, w0 + (i + 1) * fan_out + j]
                        wc = params[m, w0 + (i + 2) * fan_out + j]
                        wd = params[m, w0 + (i + 3) * fan_out + j]
                        for r in range(n):
                            acts[here + j, r] += (
                                wa * acts[below + i, r]
                                + wb * acts[below + i + 1, r]
                                + wc * acts[below + i + 2, r]
                                + wd * acts[below + i + 3, r]
                            )
                    for i in range(fan_in - fan_in % 4, fan_in):
                        w = params[m, w0 + i * fan_out + j]
                        for r in range(n):
                            acts[here + j, r] += w * acts[below + i, r]
                if k < layers - 1:
                    for j in range(fan_out):
                        mask0 = (here - n_inputs + j) * batch
                        for r in range(n):
                            kept = draws[mask0 + r] >= dropped
                            acts[here + j, r] = max(acts[here + j, r], zero) * keep_scale if kept else zero
            # backward: each member's loss is its mean over the batch
            out = unit_start[layers]
            scale = np.float32(2.0) / np.float32(n)
            for r in range(n):
                delta[0, r] = (acts[out, r] - batches_y[b, r]) * scale
            for k in range(layers - 1, -1, -1):
                fan_in, fan_out, w0 = sizes[k], sizes[k + 1], offsets[k]
                below = unit_start[k]
                for j in range(fan_out):
                    s = zero
                    for r in range(n):
                        s += delta[j, r]
                    grad[w0 + fan_in * fan_out + j] = s
                for i in range(fan_in):
                    # four units per pass: the input row is loaded once for four sums
                    for j in range(0, fan_out - 3, 4):
                        sa, sb, sc, sd = zero, zero, zero, zero
                        for r in range(n):
                            x = acts[below + i, r]
                            sa += x * delta[j, r]
                            sb += x * delta[j + 1, r]
                            sc += x * delta[j + 2, r]
                            sd += x * delta[j + 3, r]
                        g0 = w0 + i * fan_out + j
                        grad[g0], grad[g0 + 1], grad[g0 + 2], grad[g0 + 3] = sa, sb, sc, sd
                    for j in range(fan_out - fan_out % 4, fan_out):
                        s = zero
                        for r in range(n):
                            s += acts[below + i, r] * delta[j, r]
                        grad[w0 + i * fan_out + j] = s
                if k > 0:
                    # four units below at a time over four units here at a time, as in the forward pass
                    for i0 in range(0, fan_in - fan_in % 4, 4):
                        for p in range(4):
                            for r in range(n):
                                delta_below[i0 + p, r] = zero
                        for j in range(0, fan_out - 3, 4):
                            (w00, w01, w02, w03, w10, w11, w12, w13, w20, w21, w22, w23, w30, w31, w32, w33) = _tile(
                                params, m, w0 + i0 * fan_out + j, fan_out
                            )
                            for r in range(n):
                                d0, d1, d2, d3 = delta[j, r], delta[j + 1, r], delta[j + 2, r], delta[j + 3, r]
                                delta_below[i0, r] += w00 * d0 + w01 * d1 + w02 * d2 + w03 * d3
                                delta_below[i0 + 1, r] += w10 * d0 + w11 * d1 + w12 * d2 + w13 * d3
                                delta_below[i0 + 2, r] += w20 * d0 + w21 * d1 + w22 * d2 + w23 * d3
                                delta_below[i0 + 3, r] += w30 * d0 + w31 * d1 + w32 * d2 + w33 * d3
                        for j in range(fan_out - fan_out % 4, fan_out):
                            g = w0 + i0 * fan_out + j
                            wa, wb = params[m, g], params[m, g + fan_out]
                            wc, wd = params[m, g + 2 * fan_out], params[m, g + 3 * fan_out]
                            for r in range(n):
                                d = delta[j, r]
                                delta_below[i0, r] += wa * d
                                delta_below[i0 + 1, r] += wb * d
                                delta_below[i0 + 2, r] += wc * d
                                delta_below[i0 + 3, r] += wd * d
                    for i in range(fan_in - fan_in % 4, fan_in):
                        for r in range(n):
                            delta_below[i, r] = zero
                        for j in range(fan_out):
                            w = params[m, w0 + i * fan_out + j]
                            for r in range(n):
                                delta_below[i, r] += w * delta[j, r]
                    # through dropout and the ReLU: a kept unit with a positive input passes the
                    # gradient times the keep scale (and only such a unit's output is positive)
                    for i in range(fan_in):
                        for r in range(n):
                            delta_below[i, r] = delta_below[i, r] * keep_scale if acts[below + i, r] > zero else zero
                    delta, delta_below = delta_below, delta
            # Adam, as torch.optim.Adam (no weight decay, no amsgrad)
            correction1 = np.float32(1.0 - beta1**step)
            correction2_sqrt = np.float32(np.sqrt(1.0 - beta2**step))
            step_size = lr / correction1
            for q in range(n_params):
                g = grad[q]
                moment1[m, q] = b1 * moment1[m, q] + (one - b1) * g
                moment2[m, q] = b2 * moment2[m, q] + (one - b2) * g * g
                params[m, q] -= step_size * moment1[m, q] / (np.sqrt(moment2[m, q]) / correction2_sqrt + epsilon)
