"""Training sweeps (``ipe-gym train``) and their evaluation (``ipe-gym evaluate``)."""

import csv
import json

import numpy as np
import pytest

import ipe_gym.learning.sweep as sweep_module
from ipe_gym.data import collect, read_dataset
from ipe_gym.data.baseline_flights import make_baseline
from ipe_gym.learning.ensemble import TrainSettings
from ipe_gym.learning.evaluation import evaluate_run
from ipe_gym.learning.split import split_by_trial
from ipe_gym.learning.sweep import (
    expand_windows,
    member_seeds,
    parse_configuration,
    read_errors,
    read_scores,
    train_sweep,
)

SETTINGS = TrainSettings(epochs=2, batch_size=64)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sweep")
    path = collect(
        "IPECeiling-v0",
        folder / "c.parquet",
        trials=4,
        duration=20.0,
        seed=1,
        workers=1,
        progress=False,
        trajectory_params={"period": 20.0, "near": 1.5, "far": 6.3},
    )
    baseline = make_baseline("IPECeiling-v0", folder / "b.json", trials=2, duration=5.0, workers=1, progress=False)
    return path, folder / "b.json", baseline


def _constant_by_hand(data_path, seed, d_max):
    """The training split's median ceiling distance, scored on the test split: (prediction, accuracy, MAE)."""
    data = read_dataset(data_path)
    train, test = split_by_trial(data.columns["trial"], 0.7, seed)
    d = data.columns["d_ceiling"].astype(float)
    prediction = np.median(d[train])
    mae = np.mean(np.abs(d[test] - prediction))
    return prediction, 1 - mae / d_max, mae


def test_sweep_writes_the_table_and_resumes(dataset, tmp_path, monkeypatch):
    data, baseline_path, _ = dataset
    out = train_sweep(
        data, ["I1", "I4"], tmp_path / "run", networks=6, baseline=baseline_path, settings=SETTINGS, progress=False
    )
    with (out / "accuracy.csv").open() as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == 12 and {r["config"] for r in rows} == {"I1", "I4"}
    assert [int(r["seed"]) for r in rows if r["config"] == "I1"] == member_seeds(0, "I1", 6)
    assert len({r["data_sha256"] for r in rows}) == 1
    # the scale is the far end of the training sinusoid (6.3 R), not the env's ray cap (0.5 m)
    run = json.loads((out / "run.json").read_text())
    radius = read_dataset(data).metadata["rotor_radius"]
    assert run["d_max"] == pytest.approx(6.3 * radius) and run["ray_cap"] == 0.5
    assert run["d_max_source"] == "the far end of the training sinusoid"
    # each network's MAE, and its accuracy on that scale: 1 - MAE / d_max, from the same predictions
    errors, scores = read_errors(out), read_scores(out)
    for name in ("I1", "I4"):
        saved = np.load(out / f"{name}.npz")
        np.testing.assert_allclose(errors[name], saved["mae"])
        np.testing.assert_allclose(scores[name], 1 - errors[name] / run["d_max"], rtol=1e-12)
    prediction, constant_accuracy, constant_mae = _constant_by_hand(data, 0, run["d_max"])
    constant = json.loads((out / "constant.json").read_text())
    assert constant["prediction_m"] == pytest.approx(prediction, rel=1e-12)
    assert constant["accuracy"] == pytest.approx(constant_accuracy, rel=1e-12)
    assert constant["mae_m"] == pytest.approx(constant_mae, rel=1e-12) and constant["d_max"] == run["d_max"]
    assert all(s.max() <= 1.0 for s in scores.values())
    power = json.loads((out / "power_model.json").read_text())
    assert power["fitted"] and power["accuracy"] <= 1.0
    assert power["accuracy"] == pytest.approx(1 - power["mae_m"] / run["d_max"], rel=1e-12)
    # resume: finished configurations are not trained again, a new one is
    trained = []
    real = sweep_module.train_ensemble
    monkeypatch.setattr(
        sweep_module,
        "train_ensemble",
        lambda X, y, seeds, s, progress: (trained.append(len(seeds)), real(X, y, seeds, s, progress=False))[1],
    )
    train_sweep(data, ["I1", "I4", "I6"], out, networks=6, baseline=baseline_path, settings=SETTINGS, progress=False)
    assert trained == [6] and set(read_scores(out)) == {"I1", "I4", "I6"}
    with pytest.raises(ValueError, match="other settings"):
        train_sweep(data, ["I1"], out, networks=7, baseline=baseline_path, settings=SETTINGS, progress=False)


def test_evaluate_reports_table_aso_and_plots(dataset, tmp_path, capsys):
    data, baseline_path, _ = dataset
    out = train_sweep(
        data, ["I1", "I6"], tmp_path / "run", networks=8, baseline=baseline_path, settings=SETTINGS, progress=False
    )
    report = evaluate_run(out, num_bootstrap=200)
    printed = capsys.readouterr().out
    assert "I1" in printed and "eps_min" in printed and "power model" in printed
    # beside the table: the scale, each configuration's MAE in mm and R, the constant predictor
    radius = read_dataset(data).metadata["rotor_radius"]
    d_max = json.loads((out / "run.json").read_text())["d_max"]
    assert f"d_max = {d_max:.3f} m = 6.3 R, the far end of the training sinusoid" in printed
    assert "MAE mm" in printed and "MAE R" in printed
    errors = read_errors(out)
    table = printed.split("eps_min")[0].splitlines()
    rows = {line.split()[0]: line.split() for line in table if line.split()}
    for name in ("I1", "I6"):
        summary = report["summary"][name]
        assert summary["mae_mm"] == pytest.approx(1000 * np.median(errors[name]), rel=1e-12)
        assert summary["mae_R"] == pytest.approx(np.median(errors[name]) / radius, rel=1e-12)
        assert float(rows[name][-2]) == pytest.approx(summary["mae_mm"], abs=0.05)
        assert float(rows[name][-1]) == pytest.approx(summary["mae_R"], abs=0.005)
    _, constant_accuracy, constant_mae = _constant_by_hand(data, 0, d_max)
    assert report["constant"]["accuracy"] == pytest.approx(constant_accuracy, rel=1e-12)
    assert float(rows["constant"][2]) == pytest.approx(100 * constant_accuracy, abs=0.005)
    assert float(rows["constant"][-2]) == pytest.approx(1000 * constant_mae, abs=0.05)
    assert report["d_max"]["m"] == d_max and report["d_max"]["R"] == pytest.approx(6.3)
    labels = [row["label"] for row in report["references"]]
    assert labels == ["power model", "constant"]
    assert report["configs"] == ["I1", "I6"] and len(report["aso"]) == 2
    assert report["aso"][0][0] is None and 0 <= report["aso"][0][1] <= 1
    for picture in ("boxplot.png", "traces.png"):
        assert (out / picture).stat().st_size > 10_000
    with pytest.raises(FileNotFoundError, match="train the run first"):
        read_scores(tmp_path / "nothing")


def test_the_train_command_prints_the_table_with_mae_and_the_constant(dataset, tmp_path, capsys):
    from ipe_gym.cli import main

    data, baseline_path, _ = dataset
    out = tmp_path / "run"
    assert (
        main(["train", "--data", str(data), "--configs", "I1", "--networks", "2", "--epochs", "1", "--out", str(out)])
        == 0
    )
    printed = capsys.readouterr().out
    d_max = json.loads((out / "run.json").read_text())["d_max"]
    constant = json.loads((out / "constant.json").read_text())
    rows = {line.split()[0]: line.split() for line in printed.splitlines() if line.split()}
    assert rows["config"][-2:] == ["MAE", "R"] and f"Eq. (11) on d_max = {d_max:.3f} m = 6.3 R" in printed
    assert float(rows["I1"][-2]) == pytest.approx(1000 * np.median(read_errors(out)["I1"]), abs=0.05)
    assert float(rows["constant"][2]) == pytest.approx(100 * constant["accuracy"], abs=0.005)


def test_a_run_on_the_old_ray_cap_scale_is_refused_and_still_reported(dataset, tmp_path, capsys):
    data, baseline_path, _ = dataset
    out = train_sweep(data, ["I1"], tmp_path / "run", networks=2, settings=SETTINGS, progress=False)
    # the files of a run trained before d_max was the training range: scored on the 0.5 m ray cap,
    # no d_max_source, ray_cap, mae_m column or constant.json
    run = json.loads((out / "run.json").read_text())
    old = {k: v for k, v in run.items() if k not in ("d_max_source", "ray_cap")} | {"d_max": 0.5}
    (out / "run.json").write_text(json.dumps(old))
    with (out / "accuracy.csv").open() as stream:
        rows = list(csv.DictReader(stream))
    old_scores = [1 - float(r["mae_m"]) / 0.5 for r in rows]
    lines = ["config,network,seed,accuracy,data_sha256"] + [
        f"{r['config']},{r['network']},{r['seed']},{score!r},{r['data_sha256']}" for r, score in zip(rows, old_scores)
    ]
    (out / "accuracy.csv").write_text("\n".join(lines) + "\n")
    (out / "constant.json").unlink()
    with pytest.raises(ValueError, match="other settings.*d_max"):  # a resume would mix two scales
        train_sweep(data, ["I1"], out, networks=2, settings=SETTINGS, progress=False)
    # its MAE by eq. (11) from its accuracies and its own d_max
    np.testing.assert_allclose(read_errors(out)["I1"], [float(r["mae_m"]) for r in rows], rtol=1e-9)
    report = evaluate_run(out, num_bootstrap=50)
    printed = capsys.readouterr().out
    assert "d_max = 0.500 m = 13.1 R, the env's ray cap (a run trained before" in printed
    assert "Constant predictor: not stored in this run" in printed
    assert report["constant"] is None and [row["label"] for row in report["references"]] == ["power model"]


def test_window_sweep(dataset, tmp_path):
    data, baseline_path, _ = dataset
    names = expand_windows(["sim_a_H"], [2, 40])
    assert names == ["sim_a_H@2", "sim_a_H@40"] and parse_configuration("I5@80", 40) == ("I5", 80)
    with pytest.raises(ValueError, match="whole number"):
        parse_configuration("I5@x", 40)
    out = train_sweep(
        data, names, tmp_path / "run", networks=4, baseline=baseline_path, settings=SETTINGS, progress=False
    )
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
    out = train_sweep(
        data,
        ["I5@6"],
        tmp_path / "run",
        networks=5,
        baseline=baseline_path,
        lowpass_hz=None,
        settings=SETTINGS,
        progress=False,
    )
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
    from ipe_gym.data.collection import Dataset
    from ipe_gym.features.channels import CHANNELS as CH
    from ipe_gym.learning.ensemble import Ensemble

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


def test_a_baseline_mistake_fails_before_the_run_folder_is_written(dataset, tmp_path):
    """A baseline of another vehicle is refused before anything is written, so the corrected run
    trains in the same folder (before, the failed run's settings stayed and refused it)."""
    from ipe_gym.features.baseline import GaussianBaseline

    data, baseline_path, _ = dataset
    good = GaussianBaseline.load(baseline_path)
    other = GaussianBaseline("another_vehicle", good.channels, good.mean, good.std)
    wrong = other.save(tmp_path / "other.json")
    out = tmp_path / "run"
    with pytest.raises(ValueError, match=r"configuration 'I4': this baseline was fitted on vehicle 'another_vehicle'"):
        train_sweep(data, ["I1", "I4"], out, networks=2, baseline=wrong, settings=SETTINGS, progress=False)
    assert not out.exists()
    partial = GaussianBaseline(good.vehicle, good.channels[:3], good.mean[:3], good.std[:3])  # lacks a channel I4 reads
    with pytest.raises(ValueError, match=r"configuration 'I4': the baseline has no channel"):
        train_sweep(data, ["I4"], out, networks=2, baseline=partial.save(tmp_path / "p.json"), progress=False)
    assert not out.exists()
    train_sweep(data, ["I4"], out, networks=2, baseline=baseline_path, settings=SETTINGS, progress=False)
    assert (out / "I4.npz").is_file()
