"""The IPE defaults reproduce the magnitudes of the paper's section II and Fig. 2."""

import numpy as np
import pytest

from ipe_gym.calibration import calibrate
from ipe_gym.envs.base import IPEEnv


@pytest.fixture(scope="module")
def table():
    return {
        surface: {row.distance_ratio: row for row in calibrate(surface, (1.2, 8.0), settle=3.0, average=1.0)}
        for surface in ("ground", "ceiling", "wall")
    }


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


QUAD1250_RADIUS, QUAD1250_ROTOR_HEIGHT = 0.127, 0.05  # assets/vehicles/quad1250.xml


@pytest.fixture(scope="module")
def quad1250_table():
    return {
        surface: calibrate(surface, (1.2, 4.0), config={"vehicle": "quad1250"}, settle=2.0, average=0.5)
        for surface in ("ground", "ceiling", "wall")
    }


@pytest.mark.parametrize("surface", ["ground", "ceiling", "wall"])
def test_quad1250_calibrates_in_every_shipped_scene(quad1250_table, surface):
    near, far = quad1250_table[surface]
    # the far reference is as far as the 2.1 m tall arena allows, a rotor radius inside it
    assert 4.0 < near.reference_ratio < 25.0
    if surface == "wall":
        assert near.change_percent > far.change_percent > 0  # the front pair works harder near the wall
        assert near.change_percent == pytest.approx(7.0, abs=1.5)
        return
    # hovering needs T = m g / ratio, and the command is sqrt(T / T_max) (quadratic thrust curve)
    env = IPEEnv(scene=surface, config={"vehicle": "quad1250"})
    model = getattr(env.simulator.effects_model, surface)
    for row in (near, far):
        ratio = model(np.array([row.distance_ratio, row.reference_ratio]))
        expected = 100.0 * (np.sqrt(ratio[1] / ratio[0]) - 1.0)
        assert row.change_percent == pytest.approx(expected, abs=0.05), row
    assert near.change_percent < far.change_percent < 0


def test_quad1250_far_hover_is_chosen_from_the_arena_and_the_rotor_radius():
    rows = {
        s: calibrate(s, (1.2,), config={"vehicle": "quad1250"}, settle=0.5, average=0.1)[0]
        for s in ("ground", "ceiling")
    }
    # arena z in [0, 2.1], kept a rotor radius inside; rotor plane 5 cm above the centre of mass
    ground_reach = (2.1 - QUAD1250_RADIUS + QUAD1250_ROTOR_HEIGHT) / QUAD1250_RADIUS
    ceiling_reach = (1.5 - QUAD1250_ROTOR_HEIGHT - QUAD1250_RADIUS) / QUAD1250_RADIUS  # plate's face 1.5 m up
    assert rows["ground"].reference_ratio == pytest.approx(ground_reach)
    assert rows["ceiling"].reference_ratio == pytest.approx(ceiling_reach)


def test_a_ratio_beyond_the_arena_is_a_clear_error():
    with pytest.raises(ValueError, match=r"at most 10\.42 R from the ceiling inside 'scene\.arena'"):
        calibrate("ceiling", (1.2, 12.0), config={"vehicle": "quad1250"}, settle=0.5, average=0.1)


def test_ceiling_calibration_ignores_the_floor():
    """Under the ceiling at d/R = 4 the quad1250's rotors are 1.0 m above the floor, within reach of
    its ground effect; the calibration keeps only the ceiling, so the floor adds nothing."""
    rows = calibrate(
        "ceiling",
        (4.0,),
        config={"vehicle": "quad1250", "proximity": {"ceiling": {"model": "none"}}},
        settle=2.0,
        average=0.5,
    )
    assert rows[0].change_percent == pytest.approx(0.0, abs=1e-6)


def test_noisy_calibration_keeps_the_magnitudes_under_the_physical_preset():
    """With every nuisance effect on, averaged over seeds (each seed's near and far hover share its
    pack, motors and payload), the ground's change at 1.2 R stays the noiseless one's, about 10 %."""
    noiseless = calibrate("ground", [1.2], settle=3.0, average=2.0)[0].change_percent
    noisy = calibrate("ground", [1.2], settle=3.0, average=4.0, seeds=2)[0].change_percent
    assert noiseless == pytest.approx(-10.0, abs=0.1)
    assert noisy == pytest.approx(noiseless, abs=0.3)
    with pytest.raises(ValueError, match="seeds must be"):
        calibrate("ground", [1.2], seeds=-1)


def test_the_readme_table_is_what_calibrate_prints():
    """The README's noiseless cf134 table (``ipe-gym calibrate``, its defaults) row by row, to the
    two decimals it prints: a change to the physics that moves it must move the README too."""
    from pathlib import Path

    from ipe_gym.calibration import DEFAULT_RATIOS

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text().splitlines()
    labels = {"ground": "| ground: mean command change", "ceiling": "| ceiling: mean command change"}
    labels["wall"] = "| wall: front-minus-back pair difference"
    for surface, label in labels.items():
        (line,) = [line for line in readme if line.startswith(label)]
        printed = [float(cell.strip().rstrip("%")) for cell in line.strip("|").split("|")[1:]]
        measured = [round(row.change_percent, 2) for row in calibrate(surface, DEFAULT_RATIOS)]
        assert printed == measured, surface
