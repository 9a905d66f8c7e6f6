"""Batched ensembles, the accuracy of eq. (11), the split by trial and the power-model baseline."""

import dataclasses
import itertools
import math

import numpy as np
import pytest
import torch

from ipe_gym.data.trajectories import far_ratio
from ipe_gym.learning import (
    Ensemble,
    PowerModel,
    TrainSettings,
    accuracy,
    fused,
    split_by_trial,
    summarize,
    train_ensemble,
)
from ipe_gym.learning.accuracy import accuracy_scale, constant_predictor, mean_absolute_error, summarize_errors
from ipe_gym.learning.ensemble import ENGINES, apply_dropout, draw_masks, init_parameters, keep_threshold

SETTINGS = TrainSettings(hidden=(24, 24, 24), dropout=0.1, epochs=3, batch_size=32, learning_rate=3e-3, mask_chunk=4)


def _data(n=300, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 5)).astype(np.float32)
    y = (0.2 + 0.05 * np.tanh(X[:, 0] - X[:, 1]) + 0.005 * rng.normal(size=n)).astype(np.float32)
    return X, y


def _masks_of_each_step(generator, seed, settings, n_batches):
    """Per Adam step, (batch, sum(hidden)) keep-masks as the member with this seed draws them: the
    torch engine from the member's generator (after its weights), the fused one from its key."""
    if settings.engine == "torch":
        while True:
            for start in range(0, n_batches, settings.mask_chunk):
                chunk = min(settings.mask_chunk, n_batches - start)
                yield from draw_masks(generator, settings.hidden, chunk, settings.batch_size, settings.dropout)
    key, (threshold, _) = fused.member_key(seed), keep_threshold(settings.dropout)
    for step in itertools.count(1):
        yield torch.from_numpy(fused.keep_masks(key, step, settings.batch_size, sum(settings.hidden), threshold + 128))


def _train_alone(X, y, seed, settings):
    """One network trained by an ordinary loop: its own parameters, matmuls, autograd and
    torch.optim.Adam, the same initialisation and dropout masks as an ensemble member with this
    seed (drawn as the settings' engine draws them), the same batches."""
    g = torch.Generator().manual_seed(seed)
    layers = [
        (w.clone().requires_grad_(), b.clone().requires_grad_())
        for w, b in init_parameters(g, (X.shape[1], *settings.hidden, 1))
    ]
    Xt, yt = torch.from_numpy(X), torch.from_numpy(y)
    x_mean, x_std, y_mean, y_std = Xt.mean(0), Xt.std(0).clamp_min(1e-8), yt.mean(), yt.std().clamp_min(1e-8)
    Xs, ys = (Xt - x_mean) / x_std, (yt - y_mean) / y_std
    opt = torch.optim.Adam([p for layer in layers for p in layer], lr=settings.learning_rate)
    shuffle = torch.Generator().manual_seed(settings.shuffle_seed)
    _, keep = keep_threshold(settings.dropout)
    n_batches = math.ceil(len(X) / settings.batch_size)
    masks = _masks_of_each_step(g, seed, settings, n_batches)
    for _ in range(settings.epochs):
        order = torch.randperm(len(X), generator=shuffle)
        for b in range(n_batches):
            index = order[b * settings.batch_size : (b + 1) * settings.batch_size]
            mask = next(masks)[: len(index)].bool()
            h, offset = Xs[index], 0
            for k, width in enumerate(settings.hidden):
                h = torch.relu(h @ layers[k][0] + layers[k][1])
                h = apply_dropout(h, mask[:, offset : offset + width], keep)
                offset += width
            out = (h @ layers[-1][0] + layers[-1][1])[:, 0]
            loss = ((out - ys[index]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
    return [w.detach() for w, _ in layers], [b.detach() for _, b in layers]


@pytest.mark.parametrize("hidden", [(24, 24, 24), (6, 9, 3)], ids=["paper", "widths-off-the-tiles"])
@pytest.mark.parametrize("engine", ENGINES)
def test_an_ensemble_member_trains_like_the_same_network_alone(engine, hidden):
    # 300 samples in batches of 32: the last batch of each epoch is short. The fused kernel works in
    # tiles of four units; 5 inputs and widths 6, 9 and 3 reach every one of its remainder loops
    settings = dataclasses.replace(SETTINGS, engine=engine, hidden=hidden)
    X, y = _data()
    seeds = [11, 12, 13, 14, 15]
    ensemble = train_ensemble(X, y, seeds, settings, progress=False)
    for member in (0, 3):
        weights, biases = _train_alone(X, y, seeds[member], settings)
        for k in range(len(weights)):
            torch.testing.assert_close(ensemble.weights[k][member].detach(), weights[k], rtol=1e-4, atol=1e-5)
            torch.testing.assert_close(ensemble.biases[k][member, 0].detach(), biases[k], rtol=1e-4, atol=1e-5)
    # members differ (own initialisation and masks), and training helped
    assert not torch.allclose(ensemble.weights[0][0], ensemble.weights[0][1])
    before = Ensemble(X.shape[1], seeds, settings)
    before.x_mean, before.x_std, before.y_mean, before.y_std = (
        ensemble.x_mean,
        ensemble.x_std,
        ensemble.y_mean,
        ensemble.y_std,
    )
    assert np.all(accuracy(y, ensemble.predict(X), 0.5) > accuracy(y, before.predict(X), 0.5))


@pytest.mark.parametrize("engine", ENGINES)
def test_fewer_rows_than_one_batch_train_as_one_short_batch(engine):
    """13 rows in batches of 32 (a tiny `ipe-gym train` or `models` run): each epoch is one short
    batch, trained as the same network alone would be (the fused engine pads it to a whole batch
    and must not read the padding)."""
    settings = dataclasses.replace(SETTINGS, engine=engine)
    X, y = _data(n=13)
    ensemble = train_ensemble(X, y, [21, 22], settings, progress=False)
    weights, biases = _train_alone(X, y, 22, settings)
    for k in range(len(weights)):
        torch.testing.assert_close(ensemble.weights[k][1].detach(), weights[k], rtol=1e-4, atol=1e-5)
        torch.testing.assert_close(ensemble.biases[k][1, 0].detach(), biases[k], rtol=1e-4, atol=1e-5)


def test_the_fused_kernel_keeps_the_configured_fraction_and_refuses_mismatched_arrays():
    threshold, keep = keep_threshold(0.1)
    masks = np.stack([fused.keep_masks(fused.member_key(seed), 1, 64, 72, threshold + 128) for seed in range(50)])
    assert masks.shape == (50, 64, 72)
    assert masks.mean() == pytest.approx(keep, abs=0.002)
    # the steps and the members draw different masks
    assert not np.array_equal(masks[0], masks[1])
    assert not np.array_equal(masks[0], fused.keep_masks(fused.member_key(0), 2, 64, 72, threshold + 128))
    params = np.zeros((1, 5 * 3 + 3 + 3 + 1), np.float32)
    with pytest.raises(ValueError, match="layer sizes"):
        fused.train_epoch(
            np.zeros((1, 4, 8), np.float32),  # 4 inputs where the sizes say 5
            np.zeros((1, 8), np.float32),
            np.array([8]),
            np.array([fused.member_key(0)], np.uint64),
            0,
            params,
            np.zeros_like(params),
            np.zeros_like(params),
            np.array([5, 3, 1]),
            26,
            1e-3,
            0.9,
            0.999,
            1e-8,
        )


def test_settings_refuse_an_unknown_engine_and_impossible_values():
    with pytest.raises(ValueError, match="engine must be one of fused, torch, got 'cuda'"):
        TrainSettings(engine="cuda")
    with pytest.raises(ValueError, match="dropout"):
        TrainSettings(dropout=1.0)
    with pytest.raises(ValueError, match="batch_size"):
        TrainSettings(batch_size=0)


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


R = 0.0381  # cf134's rotor radius, m


def _metadata(**changes):
    """Dataset metadata as ``collect`` writes them for a ceiling sinusoid over [1.3, 6.3] R."""
    return {
        "rotor_radius": R,
        "d_max": 0.5,
        "surface": "ceiling",
        "trajectory": "sinusoid",
        "trajectory_params": {"near": 1.3, "far": 6.3},
        "trajectory_far_ratio": 6.3,
        **changes,
    }


def test_accuracy_scale_is_the_far_end_of_the_training_sinusoid():
    train = np.array([0.05, 0.2, 0.5])
    scale = accuracy_scale(_metadata(), "ceiling", train)
    assert scale.d_max == pytest.approx(6.3 * R) and scale.ratio == pytest.approx(6.3)
    assert scale.describe() == "d_max = 0.240 m = 6.3 R, the far end of the training sinusoid"
    # the stored bound is the one used, whatever the params say (a later default change must not move it)
    assert accuracy_scale(_metadata(trajectory_far_ratio=5.0), "ceiling", train).ratio == pytest.approx(5.0)
    # a bound beyond the ray cap: cut to the cap, which no label exceeds
    capped = accuracy_scale(_metadata(trajectory_far_ratio=20.0), "ceiling", train)
    assert capped.d_max == 0.5 and "ray cap" in capped.source


def test_accuracy_scale_of_metadata_written_before_the_far_bound_was_stored():
    old = _metadata()
    del old["trajectory_far_ratio"]
    assert accuracy_scale(old, "ceiling", [0.1]).ratio == pytest.approx(6.3)  # from the stored params
    # parameters not stored: the trajectory's defaults (sinusoid far 6.3, waypoints far 8, hover max ratio 8)
    assert accuracy_scale({**old, "trajectory_params": {}}, "ceiling", [0.1]).ratio == pytest.approx(6.3)
    assert accuracy_scale(
        {**old, "trajectory": "waypoints", "trajectory_params": {}}, "ceiling", [0.1]
    ).ratio == pytest.approx(8.0)
    hover = {**old, "trajectory": "hover", "trajectory_params": {"ratios": [1.5, 4.0, 2.0]}}
    assert accuracy_scale(hover, "ceiling", [0.1]).ratio == pytest.approx(4.0)
    assert far_ratio("hover", {}) == 8.0 and far_ratio("route", {}) is None and far_ratio("free", {}) is None


def test_accuracy_scale_without_a_far_bound_is_the_largest_training_distance_below_the_ray_cap():
    train = np.array([0.12, 0.31, 0.5, 0.5, 0.07])  # 0.5: capped, the obstacle out of range
    route = _metadata(trajectory="route", trajectory_params={}, trajectory_far_ratio=None)
    scale = accuracy_scale(route, "ceiling", train)
    assert scale.d_max == pytest.approx(0.31) and "largest training ceiling distance" in scale.source
    assert "route has no far bound" in scale.source
    # the sinusoid follows the ceiling: its bound says nothing of the wall distance
    wall = accuracy_scale(_metadata(), "wall", train)
    assert wall.d_max == pytest.approx(0.31) and "follows the ceiling" in wall.source
    # old metadata of a route: the same rule
    old_route = {k: v for k, v in route.items() if k != "trajectory_far_ratio"}
    assert accuracy_scale(old_route, "ceiling", train).d_max == pytest.approx(0.31)
    unknown = accuracy_scale({**old_route, "trajectory": "spiral"}, "ceiling", train)
    assert unknown.d_max == pytest.approx(0.31) and "'spiral' is unknown" in unknown.source
    # the obstacle never within the ray cap: the cap
    assert accuracy_scale(route, "ceiling", np.full(4, 0.5)).d_max == 0.5


def test_constant_predictor_by_hand():
    d_train, d_test = np.array([0.1, 0.4, 0.2]), np.array([0.1, 0.3, 0.5])
    constant = constant_predictor(d_train, d_test, d_max=0.25)
    # median 0.2; errors 0.1, 0.1, 0.3: MAE 0.5 / 3; accuracy 1 - (0.5 / 3) / 0.25
    assert constant["prediction_m"] == pytest.approx(0.2)
    assert constant["mae_m"] == pytest.approx(0.5 / 3)
    assert constant["accuracy"] == pytest.approx(1 - 2 / 3)
    np.testing.assert_allclose(mean_absolute_error(d_test, np.stack([d_test, d_test + 0.01])), [0.0, 0.01])
    errors = summarize_errors(np.array([0.01, 0.03, 0.02]), R)
    assert errors["mae_mm"] == pytest.approx(20.0) and errors["mae_R"] == pytest.approx(0.02 / R)


def test_a_constant_guess_scores_88_percent_on_the_ray_cap_and_75_on_the_training_range():
    """The reason for the scale: the median of a 1.3-6.3 R sinusoid is off by 2.5 R x 2/pi on average."""
    ratio = 3.8 + 2.5 * np.sin(np.linspace(0, 2 * np.pi, 20001)[:-1])
    mae = 2.5 * 2 / np.pi
    ray_cap = constant_predictor(ratio, ratio, d_max=13.0)
    training_range = constant_predictor(ratio, ratio, d_max=6.3)
    assert ray_cap["mae_m"] == pytest.approx(mae, rel=1e-3)
    assert ray_cap["accuracy"] == pytest.approx(1 - mae / 13.0, rel=1e-4) and 0.87 < ray_cap["accuracy"] < 0.88
    assert training_range["accuracy"] == pytest.approx(1 - mae / 6.3, rel=1e-4) and training_range["accuracy"] < 0.75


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
