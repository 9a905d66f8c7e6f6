"""A user's IPE model, added from outside the package with one class and one registration call
(examples/extend_ipe_model.py), runs in the compiled simulator like a built-in."""

import gymnasium as gym
import numpy as np
import pytest


@pytest.fixture(scope="module")
def example(run_example):
    return run_example("extend_ipe_model.py")


def test_simulated_thrust_ratio_follows_the_users_formula(example):
    rows = example["hover_ratios"](heights_over_r=(1.5, 3.0, 6.0), steps=5)
    for x, simulated, formula in rows:
        # the ratio is averaged over the hub and ring rays, which a hovering vehicle's small tilt
        # spreads by well under a millimetre: 0.005 of ratio is ~2 % of the effect at 1.5 R
        assert simulated == pytest.approx(formula, abs=0.005), (x, simulated, formula)
    assert rows[0][1] > rows[1][1] > 1.0 and rows[2][1] == pytest.approx(1.0, abs=1e-9)


def test_batch_call_and_bad_parameters_name_the_key(example):
    model = example["LinearGround"](gain=0.3, reach=5.0)
    np.testing.assert_allclose(model(np.array([0.1, 2.5, 10.0, np.inf])), [1.27, 1.15, 1.0, 1.0])  # 0.1 floored to 0.5
    with pytest.raises(ValueError, match=r"proximity\.ground\.linear_ground\.reach"):
        gym.make(
            "IPEGround-v0",
            config={"proximity": {"ground": {"model": "linear_ground", "linear_ground": {"reach": -1.0}}}},
        )
    with pytest.raises(ValueError, match=r"unknown config key 'proximity\.ground\.linear_ground\.slope'"):
        gym.make("IPEGround-v0", config={"proximity": {"ground": {"linear_ground": {"slope": 1.0}}}})


def test_wall_models_cannot_be_selected_for_the_ground(example):
    with pytest.raises(ValueError, match=r"proximity\.ground\.model.*linear_ground"):
        gym.make("IPEGround-v0", config={"proximity": {"ground": {"model": "exponential_wall"}}})


def test_the_script_runs_after_its_file_was_imported_as_a_module(example):
    """The fixture ran the example under its module name. Its kernel is not cached (a cache entry
    records that name, and numba's load imports it again, which registered the model twice: 'already
    registered'), so the same file runs as a script in a new process."""
    import subprocess
    import sys
    from pathlib import Path

    from ipe_gym.kernels import cached, source_hash

    assert not cached(example["LinearGround"].kernel) and cached(source_hash)
    script = Path(__file__).resolve().parents[1] / "examples" / "extend_ipe_model.py"
    run = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    assert "simulated" in run.stdout and len(run.stdout.splitlines()) == 4
