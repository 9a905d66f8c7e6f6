"""Batched ensembles, the accuracy of eq. (11), the split by trial and the power-model baseline."""

import math

import numpy as np
import pytest
import torch

from ipe_gym.learning import Ensemble, PowerModel, TrainSettings, accuracy, split_by_trial, summarize, train_ensemble
from ipe_gym.learning.ensemble import apply_dropout, draw_masks, init_parameters, keep_threshold

SETTINGS = TrainSettings(hidden=(24, 24, 24), dropout=0.1, epochs=3, batch_size=32, learning_rate=3e-3, mask_chunk=4)


def _data(n=300, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 5)).astype(np.float32)
    y = (0.2 + 0.05 * np.tanh(X[:, 0] - X[:, 1]) + 0.005 * rng.normal(size=n)).astype(np.float32)
    return X, y


def _train_alone(X, y, seed, settings):
    """One network trained by an ordinary loop: its own parameters, matmuls and Adam, the same
    initialisation and dropout masks as an ensemble member with this seed, the same batches."""
    g = torch.Generator().manual_seed(seed)
    layers = [(w.clone().requires_grad_(), b.clone().requires_grad_())
              for w, b in init_parameters(g, (X.shape[1], *settings.hidden, 1))]
    Xt, yt = torch.from_numpy(X), torch.from_numpy(y)
    x_mean, x_std, y_mean, y_std = Xt.mean(0), Xt.std(0).clamp_min(1e-8), yt.mean(), yt.std().clamp_min(1e-8)
    Xs, ys = (Xt - x_mean) / x_std, (yt - y_mean) / y_std
    opt = torch.optim.Adam([p for layer in layers for p in layer], lr=settings.learning_rate)
    shuffle = torch.Generator().manual_seed(settings.shuffle_seed)
    _, keep = keep_threshold(settings.dropout)
    n_batches = math.ceil(len(X) / settings.batch_size)
    for _ in range(settings.epochs):
        order = torch.randperm(len(X), generator=shuffle)
        for start in range(0, n_batches, settings.mask_chunk):
            stop = min(start + settings.mask_chunk, n_batches)
            masks = draw_masks(g, settings.hidden, stop - start, settings.batch_size, settings.dropout)
            for c, b in enumerate(range(start, stop)):
                index = order[b * settings.batch_size : (b + 1) * settings.batch_size]
                h, offset = Xs[index], 0
                for k, width in enumerate(settings.hidden):
                    h = torch.relu(h @ layers[k][0] + layers[k][1])
                    h = apply_dropout(h, masks[c, : len(index), offset : offset + width], keep)
                    offset += width
                out = (h @ layers[-1][0] + layers[-1][1])[:, 0]
                loss = ((out - ys[index]) ** 2).mean()
                opt.zero_grad()
                loss.backward()
                opt.step()
    return [w.detach() for w, _ in layers], [b.detach() for _, b in layers]


def test_an_ensemble_member_trains_like_the_same_network_alone():
    X, y = _data()
    seeds = [11, 12, 13, 14, 15]
    ensemble = train_ensemble(X, y, seeds, SETTINGS, progress=False)
    for member in (0, 3):
        weights, biases = _train_alone(X, y, seeds[member], SETTINGS)
        for k in range(len(weights)):
            torch.testing.assert_close(ensemble.weights[k][member].detach(), weights[k], rtol=1e-4, atol=1e-5)
            torch.testing.assert_close(ensemble.biases[k][member, 0].detach(), biases[k], rtol=1e-4, atol=1e-5)
    # members differ (own initialisation and masks), and training helped
    assert not torch.allclose(ensemble.weights[0][0], ensemble.weights[0][1])
    before = Ensemble(X.shape[1], seeds, SETTINGS)
    before.x_mean, before.x_std, before.y_mean, before.y_std = ensemble.x_mean, ensemble.x_std, ensemble.y_mean, ensemble.y_std
    assert np.all(accuracy(y, ensemble.predict(X), 0.5) > accuracy(y, before.predict(X), 0.5))


def test_masks_keep_the_configured_fraction():
    masks = draw_masks(torch.Generator().manual_seed(0), (24, 24, 24), 64, 64, 0.1)
    assert masks.shape == (64, 64, 72) and masks.dtype == torch.bool
    assert float(masks.float().mean()) == pytest.approx(1 - 26 / 256, abs=0.002)


def test_checkpoint_round_trip_loads_with_weights_only(tmp_path):
    X, y = _data()
    ensemble = train_ensemble(X, y, [1, 2], SETTINGS, progress=False)
    path = ensemble.save(tmp_path / "ens.pt", configuration="I1")
    loaded, meta = Ensemble.load(path)
    np.testing.assert_array_equal(loaded.predict(X), ensemble.predict(X))
    assert meta == {"configuration": "I1"}
    assert torch.load(path, weights_only=True)["seeds"] == [1, 2]
    with pytest.raises(FileNotFoundError):
        Ensemble.load(tmp_path / "none.pt")
    with pytest.raises(ValueError, match="inputs must be"):
        loaded.predict(X[:, :3])


def test_accuracy_eq_11_and_summary():
    d = np.array([0.1, 0.2, 0.3])
    # 1 - mean(|e|) / d_max = 1 - (0.01 + 0.02 + 0.03) / 3 / 0.5
    assert accuracy(d, d + np.array([0.01, -0.02, 0.03]), 0.5) == pytest.approx(0.96)
    scores = accuracy(d, np.stack([d, d + 0.05, d - 0.1]), 0.5)
    np.testing.assert_allclose(scores, [1.0, 0.9, 0.8])
    summary = summarize(scores)
    assert summary["median"] == pytest.approx(90.0) and summary["iqr"] == pytest.approx(10.0)
    with pytest.raises(ValueError):
        accuracy(d, d[:2], 0.5)


def test_split_is_by_whole_trials():
    groups = np.repeat(np.arange(20), 50)
    train, test = split_by_trial(groups, 0.7, seed=3)
    assert len(np.unique(groups[train])) == 14 and len(np.unique(groups[test])) == 6
    assert not set(groups[train]) & set(groups[test])
    again, _ = split_by_trial(groups, 0.7, seed=3)
    np.testing.assert_array_equal(train, again)
    with pytest.raises(ValueError, match="2 trials"):
        split_by_trial(np.zeros(5), 0.7)


def test_power_model_recovers_its_curve_and_inverts():
    radius = 0.0381
    d = np.linspace(1.2, 8, 300) * radius
    command = -0.05 * (d / radius) ** -0.9 + 0.62
    model = PowerModel.fit(d, command + np.random.default_rng(0).normal(0, 1e-4, d.size), radius)
    assert model.b == pytest.approx(-0.9, abs=0.05) and model.c == pytest.approx(0.62, abs=0.005)
    np.testing.assert_allclose(model.distance(model.command(d[10:-10])), d[10:-10], rtol=1e-6)
    assert model.distance(np.array([10.0]))[0] == pytest.approx(d.max())  # clipped to the fitted range
