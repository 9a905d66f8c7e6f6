"""The IPE defaults reproduce the magnitudes of the paper's section II and Fig. 2."""

import pytest

from ipe_gym.calibration import calibrate


@pytest.fixture(scope="module")
def table():
    return {surface: {row.distance_ratio: row for row in calibrate(surface, (1.2, 8.0), settle=3.0, average=1.0)}
            for surface in ("ground", "ceiling", "wall")}


def test_ground_needs_ten_percent_less_command_at_1_2_R(table):
    assert table["ground"][1.2].change_percent == pytest.approx(-10.0, abs=1.5)


def test_ceiling_effect_is_about_half_the_ground_effect(table):
    ratio = table["ceiling"][1.2].change_percent / table["ground"][1.2].change_percent
    assert 0.4 < ratio < 0.6


def test_wall_pair_difference_changes_by_seven_percent(table):
    assert table["wall"][1.2].change_percent == pytest.approx(7.0, abs=1.5)


def test_every_effect_fades_below_one_percent_by_8_R(table):
    for surface in ("ground", "ceiling", "wall"):
        assert abs(table[surface][8.0].change_percent) < 1.0, surface
