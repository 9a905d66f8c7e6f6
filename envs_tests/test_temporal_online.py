"""The online temporal estimator's streaming kernels at the default size: what whole windows give,
with the reference growing over a flight's first second, and the same estimates whatever was flown
before a reset (online = offline on a recorded vector-env flight: test_temporal.py)."""

from __future__ import annotations

import numpy as np
import torch

from ipe_gym.envs.channels import columns_of
from ipe_gym.learning.temporal import TemporalEstimator, TemporalNet, TemporalSettings
from ipe_gym.learning.temporal_estimate import mix_members
from ipe_gym.learning.temporal_inputs import DEFAULT_CHANNELS, SIDE_SHIFT_COLUMNS
from ipe_gym.learning.temporal_online import OnlineTemporal, gelu_rows


def _untrained_estimator(scale) -> tuple[TemporalEstimator, dict, np.ndarray]:
    """A small untrained estimator at the default kernel, dilations, window and channels, its inputs
    standardised by ``scale`` (one number or one per input); with its channels and their column
    boundaries in a raw row."""
    torch.manual_seed(0)
    settings = TemporalSettings(members=2, hidden=8)
    channels = columns_of(DEFAULT_CHANNELS)
    sizes = np.cumsum([0] + [len(v) for v in channels.values()])
    features = sizes[-1] + len(SIDE_SHIFT_COLUMNS)
    scale = np.broadcast_to(scale, (features,))
    net = TemporalNet(features, settings)
    return TemporalEstimator(net, settings, channels, np.full(features, 0.6), scale, 0.5, 20.0), channels, sizes


def test_streaming_equals_whole_windows_at_the_default_size_and_after_a_reset():
    """The online estimator computes one new column per layer and push; at the default kernel,
    dilations and 3 s window, and across a reset of one vehicle, it gives what whole windows give,
    with the reference growing over each flight's first second."""
    features = sum(len(v) for v in columns_of(DEFAULT_CHANNELS).values()) + len(SIDE_SHIFT_COLUMNS)
    estimator, channels, sizes = _untrained_estimator(np.random.default_rng(2).uniform(0.5, 2.0, features))
    width = sizes[-1]
    assert estimator.window == 60
    flights = np.random.default_rng(1).normal(0.6, 0.05, (3, 100, width)).astype(np.float32)
    online = OnlineTemporal(estimator, n=3)
    live = []
    for t in range(100):
        if t == 50:
            online.reset(1)
        online.push({key: flights[:, t, sizes[k] : sizes[k + 1]] for k, key in enumerate(channels)})
        live.append(online.estimate())
    count = estimator.reference_count
    assert count == 20  # the first second's rows
    for i in range(3):
        start = 50 if i == 1 else 0
        # each row's reference: the mean of its flight's first `count` rows, or of its rows so far
        head = flights[i, start : start + count].astype(np.float64)
        running = (np.cumsum(head, axis=0) / np.arange(1, count + 1)[:, None]).astype(np.float32)
        for t in (0, 10, 19, 20, 49, 50, 51, 69, 70, 99):
            if t < start:
                continue
            index = np.maximum(np.arange(t - 59, t + 1), start)
            reference = running[np.minimum(index - start, count - 1)]
            whole = estimator.predict(flights[i, index][None], reference[None])
            np.testing.assert_allclose(live[t].log_mean[i], whole.log_mean[0], rtol=0, atol=1e-5)
            np.testing.assert_allclose(live[t].log_sigma[i], whole.log_sigma[0], rtol=0, atol=1e-5)
            np.testing.assert_allclose(live[t].wall_side[i], whole.wall_side[0], rtol=0, atol=1e-5)


def test_online_estimates_do_not_depend_on_what_was_flown_before_a_reset():
    """The same flight after a reset gives bitwise the same estimates, wherever the ring buffers
    stood: a closed-loop episode must not fly differently for the episodes before it."""
    estimator, channels, sizes = _untrained_estimator(0.05)
    rng = np.random.default_rng(3)
    flight, before = (rng.normal(0.6, 0.05, (steps, sizes[-1])).astype(np.float32) for steps in (80, 37))

    def estimates(online: OnlineTemporal) -> list[np.ndarray]:
        out = []
        for row in flight:
            online.push({key: row[None, sizes[k] : sizes[k + 1]] for k, key in enumerate(channels)})
            e = online.estimate()
            out.append(np.concatenate([e.log_mean[0], e.log_sigma[0], e.wall_side[0]]))
        return out

    first = estimates(OnlineTemporal(estimator, n=1))
    online = OnlineTemporal(estimator, n=1)
    for row in before:  # 37 steps: every ring stands somewhere else when the flight starts
        online.push({key: row[None, sizes[k] : sizes[k + 1]] for k, key in enumerate(channels)})
    online.reset()
    assert all(np.array_equal(a, b) for a, b in zip(first, estimates(online), strict=True))


def test_compiled_gelu_matches_torch_to_float32_rounding():
    """The push's GELU evaluates erf as a Chebyshev series (no libm call, so its loops vectorise):
    over the whole range a unit sees, and far out, it is torch's exact GELU to float32 rounding."""
    x = np.concatenate([np.linspace(-12.0, 12.0, 200_001), [-1e30, -50.0, 0.0, 1e-30, 50.0, 1e30]])
    values = x.astype(np.float32).reshape(1, -1)
    reference = torch.nn.functional.gelu(torch.from_numpy(values.astype(np.float64))).numpy()
    gelu_rows(values, np.zeros(values.shape[1], np.float32))
    # one float32 ulp of the value, or 1e-7 absolute where GELU is near zero
    tolerance = np.maximum(np.spacing(np.abs(reference).astype(np.float32)), 1e-7)
    assert np.all(np.abs(values - reference) <= tolerance)
    assert np.isnan(gelu_rows_of(np.nan))


def gelu_rows_of(x: float) -> float:
    row = np.array([[x]], np.float32)
    gelu_rows(row, np.zeros(1, np.float32))
    return float(row[0, 0])


def test_member_mixture_is_the_mean_and_the_law_of_total_variance():
    """mix_members against its formula in NumPy: the mean of the members' means, the root of the
    mean variance plus the variance of the means times each surface's temperature, the mean side as
    a unit vector, and a zero side (or a non-finite one) as zero."""
    rng = np.random.default_rng(4)
    mu, log_sigma = rng.normal(-1.0, 0.5, (2, 5, 7, 3)).astype(np.float32)
    side = rng.normal(0.0, 1.0, (5, 7, 2)).astype(np.float32)
    side[:, 3] = 0.0
    side[0, 4, 0] = np.nan
    temperature = np.array([0.8, 1.0, 1.3])
    mean, sigma, unit = np.empty((7, 3), np.float32), np.empty((7, 3)), np.empty((7, 2), np.float32)
    mix_members(mu, log_sigma, side, temperature, mean, sigma, unit)
    m64, s64 = mu.astype(np.float64), np.exp(log_sigma.astype(np.float64))
    np.testing.assert_allclose(mean, m64.mean(axis=0), rtol=0, atol=1e-6)
    np.testing.assert_allclose(sigma, np.sqrt((s64**2).mean(axis=0) + m64.var(axis=0)) * temperature, rtol=1e-6)
    average = side.astype(np.float64).mean(axis=0)
    rows = [0, 1, 2, 5, 6]
    expected = average[rows] / np.linalg.norm(average[rows], axis=1, keepdims=True)
    np.testing.assert_allclose(unit[rows], expected, rtol=0, atol=1e-6)
    assert np.all(unit[[3, 4]] == 0.0)
