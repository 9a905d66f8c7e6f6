"""The temporal estimator in the env loop (:class:`OnlineTemporal`): causal, batched over the
vehicles of a vector env, and streaming, so that each 20 Hz push costs one column per layer.

The network (:class:`ipe_gym.learning.temporal.TemporalNet`) is causal and convolutional, so an
output column of a layer is the same in every window that holds its receptive field. The online
estimator keeps, per vehicle, the last columns each convolution reads, computes the newest one per
push as one small matrix product per layer over the ensemble's members (:func:`per_member`), and
evaluates the heads on the top layer's last W' columns. Its estimates are the offline path's to
float rounding (the tests hold them to 1e-5 in log distance).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import torch
from torch import nn

from ipe_gym.learning.temporal import TemporalEstimate, TemporalEstimator, TemporalNet
from ipe_gym.learning.temporal_inputs import input_features


def per_member(conv: nn.Conv1d, members: int) -> tuple[torch.Tensor, torch.Tensor]:
    """A grouped convolution (``groups`` = members) on one output column, as per-member matrices
    (M, C_in/M * K, C_out/M) over its taps (channel-major, oldest tap first), and its bias (M, 1, C_out/M)."""
    w = conv.weight.detach()  # (C_out, C_in / M, K); member g owns output rows g*C_out/M:(g+1)*C_out/M
    out, width, kernel = w.shape
    weights = w.reshape(members, out // members, width * kernel).transpose(1, 2).contiguous()
    return weights, conv.bias.detach().reshape(members, 1, out // members)


class OnlineTemporal:
    """The estimator in the env loop, causal and batched over the vehicles of a vector env.

    :meth:`push` takes every step's observation (dict of (n, k) arrays, or (k,) for a single env);
    :meth:`estimate` gives the offline computation
    (:meth:`ipe_gym.learning.temporal.TemporalEstimator.predict` on each vehicle's window), to
    float rounding. A vehicle's first observation after :meth:`reset` fills its whole window, as
    the offline windows repeat a trial's first row.

    It streams. Each push computes only the newest column of each of the three convolutions, from
    the last 5, 9 and 17 columns of the layer below, kept per vehicle in ring buffers; the heads read
    the top layer's last W' columns (their newest and their mean). Every member sees the same inputs,
    so the first layer is one matrix product with all members' weights side by side; the others are
    one batched product over the members. The buffers are member-major, (M, n, H, columns), so no
    product needs its operands transposed. A whole window per estimate did about 20 times the
    convolution work (``benchmarks/temporal_estimator.py``).
    """

    def __init__(self, estimator: TemporalEstimator, n: int = 1):
        self.estimator, self.n = estimator, n
        self.keys = tuple(estimator.channels)
        self.width = len(estimator.columns)
        self.reference = np.zeros((n, self.width), np.float32)  # each vehicle's first row since its reset
        self.fresh = np.ones(n, bool)
        net, m = estimator.net, estimator.net.members
        body = list(net.body)
        convs, self.activations = body[0::2], body[1::2]
        self.dilations = [conv.dilation[0] for conv in convs]
        self.kernel = convs[0].kernel_size[0]
        spans = [d * (self.kernel - 1) + 1 for d in self.dilations]
        top = estimator.window - sum(span - 1 for span in spans)  # the body's output columns, W'
        first, first_bias = per_member(convs[0], m)  # the inputs repeated per member: one product
        self.first = first.transpose(0, 1).reshape(first.shape[1], -1)  # (F * K, M * H)
        self.first_bias = first_bias.reshape(-1)
        self.grouped = [per_member(conv, m) for conv in convs[1:]]
        self.mix, self.head = per_member(net.mix[0], m), per_member(net.head, m)
        self.mix_activation = net.mix[1]
        hidden = convs[0].out_channels // m
        # ring buffers: the standardised inputs, each layer's outputs, the last W' of the top layer
        self.inputs = torch.zeros(n, len(estimator.features), spans[0])
        self.rings = [torch.zeros(m, n, hidden, span) for span in [*spans[1:], top]]
        self.newest = [0] * (1 + len(self.rings))  # where each buffer's newest column is
        # each buffer's taps, oldest first, for each position of its newest column
        self.taps = [
            [torch.tensor([(p - (self.kernel - 1 - j) * d) % span for j in range(self.kernel)]) for p in range(span)]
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
        fresh = torch.from_numpy(self.fresh.copy()) if self.fresh.any() else None
        self.reference[self.fresh] = row[self.fresh]
        e, n = self.estimator, self.n
        x = (input_features(row[:, None, :], self.reference, e.shift, e.relative)[:, 0] - e.input_mean) / e.input_std
        with torch.no_grad():
            ring = self.inputs
            p = self.newest[0] = (self.newest[0] + 1) % ring.shape[2]
            ring[:, :, p] = torch.from_numpy(np.ascontiguousarray(x, np.float32))
            if fresh is not None:
                ring[fresh] = ring[fresh][:, :, p : p + 1]
            taps = ring.index_select(2, self.taps[0][p]).reshape(n, -1)  # (n, F * K)
            column = self.activations[0](torch.addmm(self.first_bias, taps, self.first))
            column = column.reshape(n, e.net.members, -1).transpose(0, 1)  # (M, n, H)
            for level, (weights, bias) in enumerate(self.grouped):
                ring = self._write(level, column, fresh)
                taps = ring.index_select(3, self.taps[level + 1][self.newest[level + 1]])
                column = self.activations[level + 1](torch.baddbmm(bias, taps.reshape(*taps.shape[:2], -1), weights))
            self._write(len(self.grouped), column, fresh)
        self.fresh[:] = False

    def _write(self, level: int, column: torch.Tensor, fresh: torch.Tensor | None) -> torch.Tensor:
        """Make ``column`` (M, n, H) the newest of ring ``level``; a fresh vehicle's ring is all this column."""
        ring = self.rings[level]
        p = self.newest[level + 1] = (self.newest[level + 1] + 1) % ring.shape[3]
        ring[..., p] = column
        if fresh is not None:
            ring[:, fresh] = column[:, fresh, :, None].expand(-1, -1, -1, ring.shape[3])
        return ring

    def estimate(self) -> TemporalEstimate:
        top = self.rings[-1]
        with torch.no_grad():
            features = torch.cat([top[..., self.newest[-1]], top.mean(dim=3)], dim=2)  # (M, n, 2H)
            (w_mix, b_mix), (w_head, b_head) = self.mix, self.head
            mixed = self.mix_activation(torch.baddbmm(b_mix, features, w_mix))
            out = torch.baddbmm(b_head, mixed, w_head)  # (M, n, 8), as TemporalNet.heads
        mu, log_sigma, side = TemporalNet.split(out)
        return self.estimator.mixture(mu.numpy(), log_sigma.numpy(), side.numpy())
