"""``ipe-gym reproduce`` at its quick size: every step of a study runs, and the report's numbers are
the run's, recomputed here from its files."""

import csv
import json

import numpy as np
import pytest

from ipe_gym.asset_files import asset_root
from ipe_gym.config import load_yaml
from ipe_gym.data import plots
from ipe_gym.data.collection import read_dataset
from ipe_gym.learning.split import split_by_trial
from ipe_gym.reproduce import SIZES, STUDIES, _zone_scores, reproduce


def _table(text, heading):
    """The rows of the Markdown table under ``heading``: first cell -> the other cells."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(heading))
    rows, header = {}, None
    for line in lines[start + 1 :]:
        if line.startswith("#"):
            break
        if not line.startswith("|") or set(line) <= set("|- "):
            continue
        cells = [c.strip() for c in line.strip("|").split("|")]
        if header is None:
            header = cells
            continue
        rows[cells[0]] = dict(zip(header[1:], cells[1:]))
    return rows


def _number(cell):
    return None if cell == "-" else float(cell)


def _recomputed_accuracy(run, radius):
    """Median and IQR (%) of each configuration's per-network accuracies in the run's accuracy.csv,
    and the median of its per-network MAE in mm and R."""
    scores, errors = {}, {}
    with (run / "accuracy.csv").open() as stream:
        for row in csv.DictReader(stream):
            scores.setdefault(row["config"], []).append(100 * float(row["accuracy"]))
            errors.setdefault(row["config"], []).append(float(row["mae_m"]))
    out = {}
    for name, values in scores.items():
        q25, median, q75 = np.percentile(values, [25, 50, 75])
        mae = np.median(errors[name])
        out[name] = {
            "median": median,
            "iqr": q75 - q25,
            "networks": len(values),
            "mae_mm": 1000 * mae,
            "mae_R": mae / radius,
        }
    return out


def _constant_by_hand(data, obstacle, d_max):
    """The training split's median distance (the sweep's split: 70/30 by trial, seed 0), its accuracy
    and MAE (m) on the test split."""
    train, test = split_by_trial(data.columns["trial"], 0.7, 0)
    d = data.columns[f"d_{obstacle}"].astype(float)
    prediction = float(np.median(d[train]))
    mae = float(np.mean(np.abs(d[test] - prediction)))
    return prediction, 100 * (1 - mae / d_max), mae


@pytest.mark.parametrize("study", ["sim-study", "wall"])
def test_quick_reproduction_report_is_the_runs_numbers(study, tmp_path, monkeypatch):
    drawn, plots_traces_figure = [], plots.traces_figure

    def traces_figure(saved, configuration, obstacle, *args, **kwargs):
        drawn.append(obstacle)
        return plots_traces_figure(saved, configuration, obstacle, *args, **kwargs)

    monkeypatch.setattr(plots, "traces_figure", traces_figure)
    report = reproduce(study, tmp_path / study, quick=True, workers=1, progress=False)
    _assert_report_is_the_runs_numbers(study, report, SIZES["quick"])
    assert drawn == [STUDIES[study].obstacle]  # traces.png names the obstacle whose distance it shows


def _assert_report_is_the_runs_numbers(study, report, size):
    out, text, spec = report.parent, report.read_text(), STUDIES[study]
    paper = load_yaml(asset_root() / "paper_results.yaml")[study]

    # the size the report states is the size of the data it flew
    data = read_dataset(out / "data.parquet")
    trials = np.unique(data.columns["trial"])
    assert len(trials) == size.trials
    assert data.columns["time"].max() == pytest.approx(size.duration, abs=1 / data.metadata["control_frequency"])
    assert f"{len(trials)} trials of {size.duration:g} s" in text

    # the scale: the far end of the study's training sinusoid, taken here from the study, not the run
    radius, far = data.metadata["rotor_radius"], spec.trajectory_params["far"]
    d_max = far * radius
    scale = f"d_max = {d_max:.3f} m = {far:.1f} R, the far end of the training sinusoid"
    assert f"Eq. (11) on {scale}." in text
    assert f"We take the same bound from our training flights: {scale}." in text  # "Why ours differ"

    # every accuracy row, recomputed from the per-network accuracies and errors of the run's CSV
    recomputed = _recomputed_accuracy(out / "run", radius)
    table = _table(text, "## Accuracy")
    expected_names = list(spec.configs) + (
        [f"{spec.window_config}@{w}" for w in size.windows] if spec.window_config else []
    )
    power_fitted = spec.obstacle != "wall"  # the paper compares no wall model
    references = (["power model"] if power_fitted else []) + ["constant"]  # after the configurations
    rows = list(table)
    assert sorted(rows[: -len(references)]) == sorted(expected_names) and rows[-len(references) :] == references
    results = json.loads((out / "results.json").read_text())
    for name in expected_names:
        row = table[name]
        assert recomputed[name]["networks"] == size.networks
        assert _number(row["ours: median %"]) == pytest.approx(recomputed[name]["median"], abs=0.005)
        assert _number(row["ours: IQR %"]) == pytest.approx(recomputed[name]["iqr"], abs=0.005)
        assert _number(row["ours: MAE mm"]) == pytest.approx(recomputed[name]["mae_mm"], abs=0.05)
        assert _number(row["ours: MAE R"]) == pytest.approx(recomputed[name]["mae_R"], abs=0.005)
        assert results["summary"][name]["median"] == pytest.approx(recomputed[name]["median"], rel=1e-12)
        # the paper's column is the paper's value for this configuration, and empty where it gives none
        assert _number(row["paper: median %"]) == paper.get("median", {}).get(name)
    # the constant predictor, recomputed from the stored data on the same split and scale
    prediction, constant_accuracy, constant_mae = _constant_by_hand(data, spec.obstacle, d_max)
    assert _number(table["constant"]["ours: median %"]) == pytest.approx(constant_accuracy, abs=0.005)
    assert _number(table["constant"]["ours: MAE mm"]) == pytest.approx(1000 * constant_mae, abs=0.05)
    assert _number(table["constant"]["ours: MAE R"]) == pytest.approx(constant_mae / radius, abs=0.005)
    assert f"{prediction:.3f} m = {prediction / radius:.1f} R, predicted for every test sample" in text
    assert results["constant"]["accuracy"] == pytest.approx(constant_accuracy / 100, rel=1e-9)
    if power_fitted:
        power = json.loads((out / "run" / "power_model.json").read_text())
        assert _number(table["power model"]["ours: median %"]) == pytest.approx(100 * power["accuracy"], abs=0.005)
        assert _number(table["power model"]["ours: MAE mm"]) == pytest.approx(1000 * power["mae_m"], abs=0.05)

    if spec.zone_scene:
        # per-zone accuracy and MAE, recomputed from the saved ensembles on the generalization flights
        zones = _zone_scores(
            out / "run", out / "zones.parquet", spec.zone_configs, spec.obstacle, out / "baseline.json", 40
        )
        zone_table = _table(text, "## Generalization flights, median accuracy")
        mae_table = _table(text, "## Generalization flights, median MAE")
        assert list(zone_table) == list(spec.zone_configs) + ["constant"]
        assert list(mae_table) == list(spec.zone_configs) + ["constant"]
        for name, per in zones["accuracy"].items():
            assert sorted(per) == list(range(1, 10))
            for zone, value in per.items():
                assert _number(zone_table[name][f"zone {zone}"]) == pytest.approx(value, abs=0.005)
                assert results["zones"]["accuracy"][name][str(zone)] == pytest.approx(value, rel=1e-9)
                mae_mm = zones["mae_mm"][name][zone]
                assert mae_table[name][f"zone {zone}"] == f"{mae_mm:.1f} ({mae_mm / 1000 / radius:.2f})"
        # the constant predictor per zone: the training median on the training run's scale
        zone_data = read_dataset(out / "zones.parquet")
        d, labels = zone_data.columns[f"d_{spec.obstacle}"].astype(float), zone_data.columns["zone"]
        for zone in range(1, 10):
            mae = np.mean(np.abs(d[labels == zone] - prediction))
            assert _number(zone_table["constant"][f"zone {zone}"]) == pytest.approx(100 * (1 - mae / d_max), abs=0.005)
            assert mae_table["constant"][f"zone {zone}"] == f"{1000 * mae:.1f} ({mae / radius:.2f})"
    else:
        assert (out / "run" / "windows.png").exists()
    for picture in ("boxplot.png", "traces.png"):
        assert (out / "run" / picture).stat().st_size > 0


def test_unknown_study():
    with pytest.raises(ValueError, match="unknown study"):
        reproduce("moon", "x", quick=True)


@pytest.mark.slow
@pytest.mark.parametrize("study", sorted(STUDIES))
def test_full_size_reproduction(study, tmp_path):
    """The paper's protocol at full size (20 trials of 5 minutes, 200 networks); IPE_GYM_SLOW=1."""
    report = reproduce(study, tmp_path / study, quick=False, progress=False)
    _assert_report_is_the_runs_numbers(study, report, SIZES["full"])
