"""Training sweeps (``ipe-gym train``) and their evaluation (``ipe-gym evaluate``)."""

import csv
import json

import numpy as np
import pytest

import ipe_gym.learning.sweep as sweep_module
from ipe_gym.data import collect
from ipe_gym.data.baseline_flights import make_baseline
from ipe_gym.learning.ensemble import TrainSettings
from ipe_gym.learning.evaluation import evaluate_run
from ipe_gym.learning.sweep import expand_windows, member_seeds, parse_configuration, read_scores, train_sweep

SETTINGS = TrainSettings(epochs=2, batch_size=64)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sweep")
    path = collect("IPECeiling-v0", folder / "c.parquet", trials=4, duration=20.0, seed=1, workers=1,
                   progress=False, trajectory_params={"period": 20.0, "near": 1.5, "far": 6.3})
    baseline = make_baseline("IPECeiling-v0", folder / "b.json", trials=2, duration=5.0, workers=1, progress=False)
    return path, folder / "b.json", baseline


def test_sweep_writes_the_table_and_resumes(dataset, tmp_path, monkeypatch):
    data, baseline_path, _ = dataset
    out = train_sweep(data, ["I1", "I4"], tmp_path / "run", networks=6, baseline=baseline_path,
                      settings=SETTINGS, progress=False)
    with (out / "accuracy.csv").open() as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == 12 and {r["config"] for r in rows} == {"I1", "I4"}
    assert [int(r["seed"]) for r in rows if r["config"] == "I1"] == member_seeds(0, "I1", 6)
    assert len({r["data_sha256"] for r in rows}) == 1
    scores = read_scores(out)
    assert all(0.5 < s.min() <= s.max() <= 1.0 for s in scores.values())
    power = json.loads((out / "power_model.json").read_text())
    assert power["fitted"] and 0.5 < power["accuracy"] <= 1.0
    # resume: finished configurations are not trained again, a new one is
    trained = []
    real = sweep_module.train_ensemble
    monkeypatch.setattr(sweep_module, "train_ensemble", lambda X, y, seeds, s, progress: (trained.append(len(seeds)), real(X, y, seeds, s, progress=False))[1])
    train_sweep(data, ["I1", "I4", "I6"], out, networks=6, baseline=baseline_path, settings=SETTINGS, progress=False)
    assert trained == [6] and set(read_scores(out)) == {"I1", "I4", "I6"}
    with pytest.raises(ValueError, match="other settings"):
        train_sweep(data, ["I1"], out, networks=7, baseline=baseline_path, settings=SETTINGS, progress=False)


def test_evaluate_reports_table_aso_and_plots(dataset, tmp_path, capsys):
    data, baseline_path, _ = dataset
    out = train_sweep(data, ["I1", "I6"], tmp_path / "run", networks=8, baseline=baseline_path,
                      settings=SETTINGS, progress=False)
    report = evaluate_run(out, num_bootstrap=200)
    printed = capsys.readouterr().out
    assert "I1" in printed and "eps_min" in printed and "power model" in printed
    assert report["configs"] == ["I1", "I6"] and len(report["aso"]) == 2
    assert report["aso"][0][0] is None and 0 <= report["aso"][0][1] <= 1
    for picture in ("boxplot.png", "traces.png"):
        assert (out / picture).stat().st_size > 10_000
    with pytest.raises(FileNotFoundError, match="train the run first"):
        read_scores(tmp_path / "nothing")


def test_window_sweep(dataset, tmp_path):
    data, baseline_path, _ = dataset
    names = expand_windows(["sim_a_H"], [2, 40])
    assert names == ["sim_a_H@2", "sim_a_H@40"] and parse_configuration("I5@80", 40) == ("I5", 80)
    with pytest.raises(ValueError, match="whole number"):
        parse_configuration("I5@x", 40)
    out = train_sweep(data, names, tmp_path / "run", networks=4, baseline=baseline_path, settings=SETTINGS, progress=False)
    evaluate_run(out, num_bootstrap=100)
    assert (out / "windows.png").stat().st_size > 10_000
    short, long = np.load(out / "sim_a_H@2.npz"), np.load(out / "sim_a_H@40.npz")
    assert short["accuracy"].shape == long["accuracy"].shape == (4,)


def test_member_seeds_are_fixed_and_distinct():
    assert member_seeds(0, "I1", 5) == member_seeds(0, "I1", 5)
    assert member_seeds(0, "I1", 5) != member_seeds(0, "I4", 5)
    assert len(set(member_seeds(3, "I6", 200))) == 200
    assert np.all(np.array(member_seeds(0, "I1", 5)) >= 0)


def test_online_estimator_matches_the_offline_features(dataset, tmp_path):
    """Unfiltered, the online estimator sees exactly the features the loader computes offline."""
    import gymnasium as gym

    from ipe_gym.data import load_inputs, read_dataset
    from ipe_gym.learning.estimator import DistanceEstimator

    data, baseline_path, baseline = dataset
    out = train_sweep(data, ["I5@6"], tmp_path / "run", networks=5, baseline=baseline_path,
                      lowpass_hz=None, settings=SETTINGS, progress=False)
    estimator = DistanceEstimator({"ceiling": out / "I5@6.pt"}, baseline=baseline, lowpass_hz=None)
    env = gym.make("IPECeiling-v0")
    obs, info = env.reset(seed=0)
    estimator.reset()
    online = [estimator.update(obs)["ceiling"]]
    rows = [obs]
    for _ in range(30):
        obs, *_ = env.step(np.array([0.0, 0.0, 0.3], np.float32))
        rows.append(obs)
        online.append(estimator.update(obs)["ceiling"])
    # the same flight through the offline path
    from ipe_gym.learning.ensemble import Ensemble
    from ipe_gym.data.collection import Dataset
    from ipe_gym.features.channels import CHANNELS as CH
    columns = {"trial": np.zeros(len(rows), np.int32), "d_ceiling": np.zeros(len(rows))}
    for key, names in CH.items():
        for i, name in enumerate(names):
            columns[name] = np.array([r[key][i] for r in rows])
    meta = read_dataset(data).metadata
    offline = load_inputs(Dataset(columns, meta), "I5", "ceiling", baseline=baseline, window=6)
    ensemble, _ = Ensemble.load(out / "I5@6.pt")
    expected = np.median(ensemble.predict(offline.X), axis=0)
    np.testing.assert_allclose([m for m, _ in online], expected, rtol=1e-5, atol=1e-6)
    assert all(spread >= 0 for _, spread in online)
    with pytest.raises(ValueError, match="not the wall"):
        DistanceEstimator({"wall": out / "I5@6.pt"}, baseline=baseline)
