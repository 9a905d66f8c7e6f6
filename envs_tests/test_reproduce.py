"""``ipe-gym reproduce`` at its quick size: every step of a study runs and the report compares."""

import json

import pytest

from ipe_gym.reproduce import STUDIES, reproduce


@pytest.mark.parametrize("study", ["sim-study", "wall"])
def test_quick_reproduction_writes_a_report_with_the_papers_numbers(study, tmp_path):
    report = reproduce(study, tmp_path / study, quick=True, workers=1, progress=False)
    text = report.read_text()
    assert "ours: median %" in text and "paper: median %" in text and "Why ours differ" in text
    assert ("51.32" in text) if study == "sim-study" else ("90.67" in text)
    results = json.loads((tmp_path / study / "results.json").read_text())
    assert set(STUDIES[study].configs) <= set(results["summary"])
    if study == "sim-study":
        assert {"sim_a_H@2", "sim_a_H@40"} <= set(results["summary"])
        assert (tmp_path / study / "run" / "windows.png").exists()
    else:
        assert set(results["zones"]["I5"]) == {str(z) for z in range(1, 10)}  # JSON keys are strings
    for picture in ("boxplot.png", "traces.png"):
        assert (tmp_path / study / "run" / picture).exists()


def test_unknown_study():
    with pytest.raises(ValueError, match="unknown study"):
        reproduce("moon", "x", quick=True)


@pytest.mark.slow
@pytest.mark.parametrize("study", sorted(STUDIES))
def test_full_size_reproduction(study, tmp_path):
    """The paper's protocol at full size (20 trials of 5 minutes, 200 networks); IPE_GYM_SLOW=1."""
    report = reproduce(study, tmp_path / study, quick=False, progress=False)
    assert report.exists()
