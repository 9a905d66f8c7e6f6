"""Rollouts of the shipped envs are bitwise those saved in envs_tests/data (reference_rollouts.py),
on the native path and on the Python loop."""

import numpy as np
import pytest
from reference_rollouts import PATH, all_rollouts


@pytest.mark.parametrize("native", ["1", "0"])
def test_rollouts_are_bitwise_the_saved_ones(monkeypatch, native):
    monkeypatch.setenv("IPE_GYM_NATIVE", native)
    saved = np.load(PATH)
    now = all_rollouts()
    assert sorted(now) == sorted(saved.files)
    for key in saved.files:
        np.testing.assert_array_equal(now[key], saved[key], err_msg=key)
