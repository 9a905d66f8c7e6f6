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
from ipe_gym.reproduce import SIZES, STUDIES, _zone_accuracy, reproduce


def _table(text, heading):
    """The rows of the Markdown table under ``heading``: first cell -> the other cells."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(heading))
    rows, header = {}, None
    for line in lines[start + 1:]:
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


def _recomputed_accuracy(run):
    """Median and IQR (%) of each configuration's per-network accuracies in the run's accuracy.csv."""
    scores = {}
    with (run / "accuracy.csv").open() as stream:
        for row in csv.DictReader(stream):
            scores.setdefault(row["config"], []).append(100 * float(row["accuracy"]))
    out = {}
    for name, values in scores.items():
        q25, median, q75 = np.percentile(values, [25, 50, 75])
        out[name] = {"median": median, "iqr": q75 - q25, "networks": len(values)}
    return out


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

    # every accuracy row, recomputed from the per-network accuracies of the run's CSV
    recomputed = _recomputed_accuracy(out / "run")
    table = _table(text, "## Accuracy")
    expected_names = list(spec.configs) + ([f"{spec.window_config}@{w}" for w in size.windows] if spec.window_config else [])
    assert sorted(table) == sorted(expected_names)
    results = json.loads((out / "results.json").read_text())
    for name, row in table.items():
        assert recomputed[name]["networks"] == size.networks
        assert _number(row["ours: median %"]) == pytest.approx(recomputed[name]["median"], abs=0.005)
        assert _number(row["ours: IQR %"]) == pytest.approx(recomputed[name]["iqr"], abs=0.005)
        assert results["summary"][name]["median"] == pytest.approx(recomputed[name]["median"], rel=1e-12)
        # the paper's column is the paper's value for this configuration, and empty where it gives none
        assert _number(row["paper: median %"]) == paper.get("median", {}).get(name)

    if spec.zone_scene:
        # per-zone accuracy, recomputed from the saved ensembles on the generalization flights
        zones = _zone_accuracy(out / "run", out / "zones.parquet", spec.zone_configs, spec.obstacle,
                               out / "baseline.json", 40, data.metadata["d_max"])
        zone_table = _table(text, "## Generalization flights")
        assert list(zone_table) == list(spec.zone_configs)
        for name, per in zones.items():
            assert sorted(per) == list(range(1, 10))
            for zone, value in per.items():
                assert _number(zone_table[name][f"zone {zone}"]) == pytest.approx(value, abs=0.005)
                assert results["zones"][name][str(zone)] == pytest.approx(value, rel=1e-9)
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
