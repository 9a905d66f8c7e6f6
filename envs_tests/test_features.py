"""Information features, pseudo-entropy, filters and baselines."""

import gymnasium as gym
import numpy as np
import pytest

from ipe_gym.features import (
    GaussianBaseline,
    IIRLowPass,
    InformationObservation,
    LowPassObservation,
    PseudoEntropyObservation,
    fit_baseline,
    iir_alpha,
    iir_lowpass,
    information,
    pseudo_entropy,
    zero_phase_lowpass,
)
from ipe_gym.features.channels import ALL_CHANNELS, CHANNELS


def _baseline(mean, std, channels=("motor_1",), vehicle="cf134"):
    return GaussianBaseline(vehicle, channels, np.atleast_1d(mean), np.atleast_1d(std))


def test_information_hand_values():
    b = _baseline(0.5, 0.1)
    # I(mu) = log(sqrt(2 pi) sigma) = 0.918939 - 2.302585; I(mu + 2 sigma) adds 2
    np.testing.assert_allclose(information(np.array([[0.5], [0.7]]), b)[:, 0], [-1.383647, 0.616353], atol=1e-6)


@pytest.mark.parametrize("delta", [0.01, 0.05, 0.3])
def test_change_of_information_is_delta_squared_over_two_sigma_squared(delta):
    """Eq. (9)."""
    b = _baseline(0.6, 0.04)
    values = np.array([[0.6], [0.6 + delta], [0.6 - delta]])
    info = information(values, b)[:, 0]
    np.testing.assert_allclose(info[1:] - info[0], delta**2 / (2 * 0.04**2), rtol=1e-12)


def test_pseudo_entropy_hand_values():
    b = _baseline(0.0, 1.0)
    # -p log p at beta = 0: 0.39894228 * 0.91893853 = 0.36660343; at +-1: 0.24197072 * 1.41893853 = 0.34334158
    values = np.array([[0.0], [1.0], [0.0], [-1.0]])
    expected = [0.36660343, 0.36660343 + 0.34334158, 2 * 0.36660343 + 0.34334158, 0.36660343 + 2 * 0.34334158]
    np.testing.assert_allclose(pseudo_entropy(values, b, window=2)[:, 0], expected, atol=1e-7)
    with pytest.raises(ValueError, match="window"):
        pseudo_entropy(values, b, window=-1)


def _amplitude(y, f, fs=20.0):
    """Amplitude of the f component of y, by projection on sine and cosine (samples miss the peak)."""
    t = np.arange(len(y)) / fs
    return 2 * np.hypot(np.mean(y * np.sin(2 * np.pi * f * t)), np.mean(y * np.cos(2 * np.pi * f * t)))


def test_iir_alpha_inverts_eq_14_and_filter_gain_matches_its_transfer_function():
    alpha = iir_alpha(2.0, 20.0)
    assert alpha * 20.0 / ((1 - alpha) * 2 * np.pi) == pytest.approx(2.0)
    t = np.arange(4000) / 20.0
    for f in (0.1, 1.0, 2.0, 5.0):
        y = iir_lowpass(np.sin(2 * np.pi * f * t), alpha)[2000:]
        w = 2 * np.pi * f / 20.0
        expected = alpha / abs(1 - (1 - alpha) * np.exp(-1j * w))  # eq. (13)'s transfer function
        assert _amplitude(y, f) == pytest.approx(expected, rel=0.01), f
    np.testing.assert_allclose(iir_lowpass(np.ones(50), alpha), 1.0)  # unit DC gain, no start-up transient


def _eq13(u, alpha, y_previous):
    """Eq. (13) written out: y[k] = alpha u[k] + (1 - alpha) y[k - 1], from y[-1] = ``y_previous``."""
    y = []
    for value in u:
        y_previous = alpha * value + (1 - alpha) * y_previous
        y.append(y_previous)
    return np.array(y)


def test_every_online_use_of_eq_13_is_the_one_filter():
    from ipe_gym.avoidance.sources import PowerModelSource, WallSide
    from ipe_gym.learning.estimator import DistanceEstimator
    from ipe_gym.learning.power_model import PowerModel

    alpha = iir_alpha(2.0, 20.0)
    channels = np.random.default_rng(0).normal(0.6, 0.05, (100, len(ALL_CHANNELS)))
    u = channels[:, 4:8]  # the side pairs
    once = IIRLowPass(alpha)
    out = np.array([once(x) for x in u])
    np.testing.assert_array_equal(out[0], u[0])  # without an initial state it starts at the first sample
    np.testing.assert_array_equal(out[1:], _eq13(u[1:], alpha, u[0]))
    once.reset(initial=u[0])  # y[-1] = u[0], as iir_lowpass starts
    np.testing.assert_array_equal(np.array([once(x) for x in u]), _eq13(u, alpha, u[0]))
    np.testing.assert_allclose(iir_lowpass(u, alpha), _eq13(u, alpha, u[0]), rtol=1e-12)
    # its users: the wall side's pair differences, the power model's mean command, the estimator's channels
    side, power = WallSide(2.0, 20.0), PowerModelSource({"ground": PowerModel(-0.1, -1.0, 0.62, 0.0381, 0.04, 0.3)})
    estimator = DistanceEstimator({}, lowpass_hz=2.0)
    for source in (side, power, estimator):
        source.reset()
    seen = {"side": [], "power": [], "estimator": []}
    for row in channels:
        observation = {key: row[[ALL_CHANNELS.index(n) for n in names]] for key, names in CHANNELS.items()}
        observation["attitude"] = np.zeros(3)
        side.update(observation)
        power.update(observation)
        estimator.update(observation)
        seen["side"].append(side.filter.value)
        seen["power"].append(power.filter.value)
        seen["estimator"].append(estimator.filter.value)
    right, left, front, back = u.T
    for name, raw in (
        ("side", np.stack([front - back, left - right], axis=1)),
        ("power", np.array([np.mean(row) for row in channels[:, :4]])),
        ("estimator", channels),
    ):
        np.testing.assert_array_equal(seen[name][0], raw[0])
        np.testing.assert_array_equal(seen[name][1:], _eq13(raw[1:], alpha, raw[0]), err_msg=name)
    low = _flight(LowPassObservation(gym.make("IPECeiling-v0"), 2.0, keys=("motor",)))
    raw = _flight(gym.make("IPECeiling-v0"))["motor"].astype(float)
    np.testing.assert_allclose(low["motor"], _eq13(raw, alpha, raw[0]), rtol=1e-6)  # float32 observations


def test_zero_phase_filter_halves_power_at_cutoff_and_keeps_phase():
    t = np.arange(6000) / 20.0
    slow, at_cutoff = np.sin(2 * np.pi * 0.2 * t), np.sin(2 * np.pi * 2.0 * t)
    out_slow = zero_phase_lowpass(slow, 2.0, 20.0)[500:-500]
    out_cut = zero_phase_lowpass(at_cutoff, 2.0, 20.0)[500:-500]
    assert _amplitude(out_slow, 0.2) == pytest.approx(1.0, abs=0.01)
    assert _amplitude(out_cut, 2.0) == pytest.approx(0.5, abs=0.01)  # Butterworth |H|^2 = 1/2, applied twice
    # zero phase: the output is in phase with the input (no lag)
    np.testing.assert_allclose(out_cut, 0.5 * at_cutoff[500:-500], atol=0.02)
    with pytest.raises(ValueError, match="Nyquist"):
        zero_phase_lowpass(slow, 12.0, 20.0)


def _flight(env, steps=60):
    obs, _ = env.reset(seed=2, options={"position": (0.0, 0.0, 1.38)})
    rows = [obs]
    for k in range(steps):
        obs, *_ = env.step(np.array([0.0, 0.0, 0.3 * np.sin(k / 6)], np.float32))
        rows.append(obs)
    return {key: np.array([r[key] for r in rows]) for key in rows[0]}


def test_online_wrappers_equal_the_offline_functions():
    baseline = GaussianBaseline("cf134", ALL_CHANNELS, np.linspace(0.1, 1.0, 17), np.linspace(0.01, 0.2, 17))
    env = PseudoEntropyObservation(InformationObservation(gym.make("IPECeiling-v0"), baseline), baseline, window=7)
    rec = _flight(env)
    for key in ("motor", "motor_pairs"):
        chosen = baseline.select(CHANNELS[key])
        raw = rec[key].astype(np.float64)
        np.testing.assert_allclose(rec[f"info_{key}"], information(raw, chosen), rtol=1e-6)
        np.testing.assert_allclose(rec[f"entropy_{key}"], pseudo_entropy(raw, chosen, 7), rtol=1e-5, atol=1e-6)
    low = _flight(LowPassObservation(gym.make("IPECeiling-v0"), 2.0, keys=("motor",)))
    raw = _flight(gym.make("IPECeiling-v0"))
    np.testing.assert_allclose(low["motor"], iir_lowpass(raw["motor"].astype(float), iir_alpha(2.0, 20.0)), rtol=1e-6)


def test_baseline_round_trip_and_errors(tmp_path):
    rng = np.random.default_rng(0)
    b = fit_baseline(rng.normal(0.6, 0.02, (500, 2)), ("motor_1", "motor_2"), "cf134", {"env_id": "IPECeiling-v0"})
    assert b.provenance["samples"] == 500
    loaded = GaussianBaseline.load(b.save(tmp_path / "b.json"))
    np.testing.assert_array_equal(loaded.mean, b.mean)
    assert loaded.channels == b.channels and loaded.provenance["env_id"] == "IPECeiling-v0"
    with pytest.raises(ValueError, match="vehicle 'cf134', not 'quad1250'"):
        loaded.select(["motor_1"], "quad1250")
    with pytest.raises(ValueError, match="no channel gyro_x"):
        loaded.select(["gyro_x"])
    with pytest.raises(FileNotFoundError, match="ipe-gym baseline"):
        GaussianBaseline.load(tmp_path / "missing.json")
    with pytest.raises(ValueError, match="std"):
        GaussianBaseline("cf134", ("motor_1",), np.array([0.5]), np.array([0.0]))
    env = gym.make("IPECeilingSim-v0")
    with pytest.raises(ValueError, match="not 'quad1250'"):
        InformationObservation(env, GaussianBaseline("cf134", ALL_CHANNELS, np.ones(17), np.ones(17)))
