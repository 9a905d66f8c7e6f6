"""The temporal estimator in the env loop (:class:`OnlineTemporal`): causal, batched over the
vehicles of a vector env, and streaming, so that each 20 Hz push costs one column per layer.

The network (:class:`ipe_gym.learning.temporal.TemporalNet`) is causal and convolutional, so an
output column of a layer is the same in every window that holds its receptive field. The online
estimator keeps, per vehicle, the last columns each convolution reads, computes the newest one per
push as one small matrix product per layer over the ensemble's members (:func:`per_member`), and
evaluates the heads on the top layer's last W' columns. Its estimates are the offline path's to
float rounding (the tests hold them to 1e-5 in log distance).

The push is compiled (:func:`first_column`, :func:`grouped_column`): in PyTorch its time went to
dispatching a dozen small operations and to GELU, not to the 2 million multiply-adds of 32
vehicles (``benchmarks/temporal_estimator.py --against``); so did the heads' (:func:`heads`), which
run at each estimate. Compiled, GELU's erf still took a third of the time as a libm call per unit,
so it is a Chebyshev series (:func:`erf_series`) whose loops vectorise.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import torch
from torch import nn

from ipe_gym.kernels import kernel
from ipe_gym.learning.temporal import TemporalEstimator, TemporalNet
from ipe_gym.learning.temporal_estimate import TemporalEstimate
from ipe_gym.learning.temporal_inputs import RunningReference, input_features


def per_member(conv: nn.Conv1d, members: int) -> tuple[torch.Tensor, torch.Tensor]:
    """A grouped convolution (``groups`` = members) on one output column, as per-member matrices
    (M, C_in/M * K, C_out/M) over its taps (channel-major, oldest tap first), and its bias (M, 1, C_out/M)."""
    w = conv.weight.detach()  # (C_out, C_in / M, K); member g owns output rows g*C_out/M:(g+1)*C_out/M
    out, width, kernel = w.shape
    weights = w.reshape(members, out // members, width * kernel).transpose(1, 2).contiguous()
    return weights, conv.bias.detach().reshape(members, 1, out // members)


def erf_series(degree: int, reach: float) -> np.ndarray:
    """Chebyshev coefficients of erf(x) / x for -``reach`` <= x <= ``reach``, in s = 2 (x / reach)^2 - 1,
    interpolated from ``math.erf`` at ``degree + 1`` Chebyshev points. erf is odd, so erf(x) / x is
    even: a smooth function of x^2, which a low degree follows closely."""

    def ratio(s: np.ndarray) -> np.ndarray:
        x = reach * np.sqrt((s + 1.0) / 2.0)
        return np.array([math.erf(v) / v if v > 0.0 else 2.0 / math.sqrt(math.pi) for v in x])

    return np.polynomial.chebyshev.chebinterpolate(ratio, degree)


# The push spends most of its time in GELU, one erf per hidden unit: 16k per step at 32 vehicles.
# libm's erf is a call per value (about 20 ns here); this series is arithmetic only, so the loops
# over a layer's units vectorise, at about a quarter of the time. Degree 20 over |x| <= 4.5 is
# within 4e-10 of math.erf, and 1 - erf(4.5) is 2e-10, so clamping beyond it costs no more: the
# GELUs match torch's exact GELU to float32 rounding (envs_tests/test_temporal_online.py).
ERF_REACH = 4.5
ERF_SERIES = erf_series(20, ERF_REACH)


@kernel(inline="always")
def _erf(x: float) -> float:
    c = min(max(x, -ERF_REACH), ERF_REACH)
    s = c * c * (2.0 / (ERF_REACH * ERF_REACH)) - 1.0
    b1, b2 = 0.0, 0.0
    for k in range(ERF_SERIES.shape[0] - 1, 0, -1):  # Clenshaw's recurrence
        b1, b2 = ERF_SERIES[k] + 2.0 * s * b1 - b2, b1
    return c * (s * b1 - b2 + ERF_SERIES[0])


@kernel(inline="always")
def _gelu(x: float) -> float:
    # nn.GELU's exact form (approximate="none"), as the network was trained with. Beyond the series'
    # reach on the negative side GELU is under 1e-9: 0, not x times the clamped series' 1e-10,
    # which would grow with x. Written so that a NaN stays NaN
    z = x * 0.7071067811865476
    return 0.5 * x * (1.0 + _erf(z)) if not z <= -ERF_REACH else 0.0


@kernel
def gelu_rows(sums: np.ndarray, bias: np.ndarray) -> None:
    """sums (n, O) <- GELU(sums + bias (O,)), in place: one pass with no call in it, so it vectorises."""
    n, width = sums.shape
    for v in range(n):
        for o in range(width):
            sums[v, o] = _gelu(sums[v, o] + bias[o])


@kernel(inline="always")  # a call per value cost more than the store
def _write_column(value: float, ring: np.ndarray, m: int, v: int, h: int, q: int, fresh: bool) -> None:
    # a fresh vehicle's ring holds this column at every position, as its offline window repeats the first row
    if fresh:
        for s in range(ring.shape[3]):
            ring[m, v, h, s] = value
    else:
        ring[m, v, h, q] = value


@kernel(fastmath=True)
def _dots(taps: np.ndarray, weights_t: np.ndarray, sums: np.ndarray) -> None:
    # sums (n, O) = taps (n, D) times weights_t (O, D) transposed: each vehicle's taps dotted with each
    # output's weights, in blocks of two vehicles by two outputs, so that per step along D four loads
    # feed four sums. The loops run D long (140-160 here), not O (32): a loop 32 long cost more in
    # overhead than in arithmetic. An odd last vehicle or output is computed twice.
    n, depth = taps.shape
    width = weights_t.shape[0]
    for v0 in range(0, n, 2):
        v1 = min(v0 + 1, n - 1)
        for o0 in range(0, width, 2):
            o1 = min(o0 + 1, width - 1)
            s00, s01, s10, s11 = np.float32(0.0), np.float32(0.0), np.float32(0.0), np.float32(0.0)
            for r in range(depth):
                a0, a1 = taps[v0, r], taps[v1, r]
                w0, w1 = weights_t[o0, r], weights_t[o1, r]
                s00 += a0 * w0
                s01 += a0 * w1
                s10 += a1 * w0
                s11 += a1 * w1
            sums[v0, o0], sums[v0, o1], sums[v1, o0], sums[v1, o1] = s00, s01, s10, s11


@kernel
def first_column(
    inputs: np.ndarray,  # (n, F, S0) float32: the standardised inputs' ring
    taps: np.ndarray,  # (K,) int64: the ring positions the convolution reads, oldest first
    weights_t: np.ndarray,  # (M * H, F * K) float32: every member's weights, each output's row contiguous
    bias: np.ndarray,  # (M * H,) float32
    fresh: np.ndarray,  # (n,) bool: vehicles whose rings are filled with this column
    out: np.ndarray,  # (M, n, H, S1) float32: the first layer's ring, written at position q
    q: int,
    gathered: np.ndarray,  # (n, F * K) and (n, M * H) float32: scratch
    sums: np.ndarray,
) -> None:
    """The first convolution's newest output column, through GELU, for every vehicle and member.
    Every member reads the same inputs, so their weights sit side by side in one product."""
    n, n_inputs, _ = inputs.shape
    members, _, hidden, _ = out.shape
    taps_n = taps.shape[0]
    for v in range(n):
        for f in range(n_inputs):
            for j in range(taps_n):
                gathered[v, f * taps_n + j] = inputs[v, f, taps[j]]
    _dots(gathered, weights_t, sums)
    gelu_rows(sums, bias)
    for v in range(n):
        for m in range(members):
            for h in range(hidden):
                _write_column(sums[v, m * hidden + h], out, m, v, h, q, fresh[v])


@kernel
def grouped_column(
    below: np.ndarray,  # (M, n, H, S) float32: the ring of the layer below
    taps: np.ndarray,  # (K,) int64: its positions the convolution reads, oldest first
    weights_t: np.ndarray,  # (M, H2, H * K) float32: per_member's weights, each output's row contiguous
    bias: np.ndarray,  # (M, 1, H2) float32
    fresh: np.ndarray,  # (n,) bool
    out: np.ndarray,  # (M, n, H2, S2) float32: this layer's ring, written at position q
    q: int,
    gathered: np.ndarray,  # (n, H * K) and (n, H2) float32: scratch
    sums: np.ndarray,
) -> None:
    """A grouped convolution's newest output column, through GELU, for every vehicle and member."""
    members, n, hidden, _ = below.shape
    taps_n, width = taps.shape[0], weights_t.shape[1]
    for m in range(members):
        for v in range(n):
            for c in range(hidden):
                for j in range(taps_n):
                    gathered[v, c * taps_n + j] = below[m, v, c, taps[j]]
        _dots(gathered, weights_t[m], sums)
        gelu_rows(sums, bias[m, 0])
        for v in range(n):
            for o in range(width):
                _write_column(sums[v, o], out, m, v, o, q, fresh[v])


@kernel
def heads(
    top: np.ndarray,  # (M, n, H, W') float32: the top layer's ring
    newest: int,  # where its newest column is
    w_mix_t: np.ndarray,  # (M, H, 2 H) float32, b_mix (M, 1, H): the 1 x 1 mixing convolution, by output row
    b_mix: np.ndarray,
    w_head_t: np.ndarray,  # (M, 8, H) float32, b_head (M, 1, 8): the output convolution, the same way
    b_head: np.ndarray,
    out: np.ndarray,  # (M, n, 8) float32
    features: np.ndarray,  # (n, 2 H) and (n, H) float32: scratch
    mixed: np.ndarray,
) -> None:
    """:meth:`ipe_gym.learning.temporal.TemporalNet.heads` on the top layer's newest column and its
    mean over the ring, for every vehicle and member: per member, the vehicles' features, then two
    products over all of them, as the body's layers do."""
    members, n, hidden, span = top.shape
    for m in range(members):
        for v in range(n):
            for h in range(hidden):
                features[v, h] = top[m, v, h, newest]
                features[v, hidden + h] = 0.0
            # each channel's column sum, oldest first: in ring order its rounding would depend on
            # where the ring happened to start, so one episode would fly differently after another.
            # Channels innermost: one running sum per channel, so the adds do not wait on each other
            for s in range(newest + 1, span):
                for h in range(hidden):
                    features[v, hidden + h] += top[m, v, h, s]
            for s in range(newest + 1):
                for h in range(hidden):
                    features[v, hidden + h] += top[m, v, h, s]
            for h in range(hidden):
                features[v, hidden + h] /= span
        _dots(features, w_mix_t[m], mixed)
        gelu_rows(mixed, b_mix[m, 0])
        _dots(mixed, w_head_t[m], out[m])
        for v in range(n):
            for k in range(out.shape[2]):
                out[m, v, k] += b_head[m, 0, k]


class OnlineTemporal:
    """The estimator in the env loop, causal and batched over the vehicles of a vector env.

    :meth:`push` takes every step's observation (dict of (n, k) arrays, or (k,) for a single env);
    :meth:`estimate` gives the offline computation
    (:meth:`ipe_gym.learning.temporal.TemporalEstimator.predict` on each vehicle's window and its
    references), to float rounding. A vehicle's first observation after :meth:`reset` fills its
    whole window, as the offline windows repeat a trial's first row, and starts its reference.

    It streams. Each push computes only the newest column of each of the three convolutions, from
    the last 5, 9 and 17 columns of the layer below, kept per vehicle in ring buffers; the heads read
    the top layer's last W' columns (their newest and their mean). Every member sees the same inputs,
    so the first layer reads each input tap once for all members' weights side by side
    (:func:`first_column`); the others run member by member (:func:`grouped_column`). The buffers
    are member-major, (M, n, H, columns). A whole window per estimate did about 20 times the
    convolution work (``benchmarks/temporal_estimator.py``).
    """

    def __init__(self, estimator: TemporalEstimator, n: int = 1):
        self.estimator, self.n = estimator, n
        self.keys = tuple(estimator.channels)
        self.width = len(estimator.columns)
        self.reference = RunningReference(n, self.width, estimator.reference_count)
        self.stiffness = estimator.running_stiffness(n)
        self.fresh = np.ones(n, bool)
        net, m = estimator.net, estimator.net.members
        body = list(net.body)
        convs, activations = body[0::2], body[1::2]
        if not all(isinstance(a, nn.GELU) and a.approximate == "none" for a in [*activations, net.mix[1]]):
            raise ValueError("the compiled push computes exact GELUs; this network has other activations")
        self.dilations = [conv.dilation[0] for conv in convs]
        self.kernel = convs[0].kernel_size[0]
        spans = [d * (self.kernel - 1) + 1 for d in self.dilations]
        top = estimator.window - sum(span - 1 for span in spans)  # the body's output columns, W'
        first, first_bias = per_member(convs[0], m)  # the inputs repeated per member: one product
        self.first = first.permute(0, 2, 1).reshape(-1, first.shape[1]).numpy().copy()  # (M * H, F * K)
        self.first_bias = first_bias.reshape(-1).numpy().copy()
        self.grouped = [
            (weights.transpose(1, 2).numpy().copy(), bias.numpy().copy())
            for weights, bias in (per_member(conv, m) for conv in convs[1:])
        ]
        # the heads' two 1 x 1 convolutions, (M, outputs, inputs) for the same products, and their biases
        self.mix, self.head = (
            (w.transpose(1, 2).numpy().copy(), b.numpy().copy())
            for w, b in (per_member(conv, m) for conv in (net.mix[0], net.head))
        )
        hidden = convs[0].out_channels // m
        # ring buffers: the standardised inputs, each layer's outputs, the last W' of the top layer
        self.inputs = np.zeros((n, len(estimator.features), spans[0]), np.float32)
        self.rings = [np.zeros((m, n, hidden, span), np.float32) for span in [*spans[1:], top]]
        # the kernels' scratch: each vehicle's taps and the products' sums, for the first layer and the others
        inputs_k = len(estimator.features) * self.kernel
        self.scratch = [
            (np.empty((n, inputs_k), np.float32), np.empty((n, m * hidden), np.float32)),
            (np.empty((n, hidden * self.kernel), np.float32), np.empty((n, hidden), np.float32)),
            (np.empty((n, 2 * hidden), np.float32), np.empty((n, hidden), np.float32)),
        ]
        self.newest = [0] * (1 + len(self.rings))  # where each buffer's newest column is
        # each buffer's taps, oldest first, for each position of its newest column
        self.taps = [
            [np.array([(p - (self.kernel - 1 - j) * d) % span for j in range(self.kernel)]) for p in range(span)]
            for d, span in zip(self.dilations, spans, strict=True)
        ]

    def reset(self, index: int | np.ndarray | None = None) -> None:
        """Forget the windows of the vehicles ``index`` (None: all); their next push fills them."""
        if index is None:
            self.fresh[:] = True
        else:
            self.fresh[index] = True

    def push(self, observation: Mapping[str, np.ndarray]) -> None:
        missing = [key for key in self.keys if key not in observation]
        if missing:
            raise ValueError(
                f"the temporal estimator reads {', '.join(missing)}, which the env does not observe: "
                f"make it with config={{'observations': {{'channels': {list(self.keys)}}}}}"
            )
        row = np.concatenate(
            [np.asarray(observation[key], np.float32).reshape(self.n, -1) for key in self.keys], axis=1
        )
        if row.shape[1] != self.width:
            raise ValueError(
                f"the observation has {row.shape[1]} values in {', '.join(self.keys)}; "
                f"the estimator was trained on {self.width}"
            )
        fresh = self.fresh.copy()
        e = self.estimator
        reference = self.reference.update(row, fresh)
        stiffness = None if self.stiffness is None else self.stiffness.update(row, fresh)[:, None, :]
        features = input_features(row[:, None, :], reference, e.shift, e.relative, stiffness)[:, 0]
        x = (features - e.input_mean) / e.input_std
        p = self.newest[0] = (self.newest[0] + 1) % self.inputs.shape[2]
        self.inputs[:, :, p] = x
        self.inputs[fresh] = self.inputs[fresh][:, :, p : p + 1]
        first_column(
            self.inputs,
            self.taps[0][p],
            self.first,
            self.first_bias,
            fresh,
            self.rings[0],
            self._advance(0),
            *self.scratch[0],
        )
        for level, (weights, bias) in enumerate(self.grouped):
            taps = self.taps[level + 1][self.newest[level + 1]]
            below, ring = self.rings[level], self.rings[level + 1]
            grouped_column(below, taps, weights, bias, fresh, ring, self._advance(level + 1), *self.scratch[1])
        self.fresh[:] = False

    def _advance(self, level: int) -> int:
        """The position ring ``level`` writes its next column at, made its newest."""
        p = self.newest[level + 1] = (self.newest[level + 1] + 1) % self.rings[level].shape[3]
        return p

    def estimate(self) -> TemporalEstimate:
        top = self.rings[-1]
        out = np.empty((top.shape[0], self.n, self.head[0].shape[1]), np.float32)  # (M, n, 8), as TemporalNet.heads
        heads(top, self.newest[-1], *self.mix, *self.head, out, *self.scratch[2])
        mu, log_sigma, side = TemporalNet.split(out)
        return self.estimator.mixture(mu, log_sigma, side)
