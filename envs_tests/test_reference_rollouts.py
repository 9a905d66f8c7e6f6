"""Rollouts of the shipped envs: the native path and the Python loop give bitwise the same numbers,
and both match those saved in envs_tests/data (reference_rollouts.py).

The saved numbers are matched to 1e-9 relative, not bitwise. numpy picks its SIMD kernels by the
CPU's instruction set, and their results can differ in the last bit from one CPU to another: on an
AVX2-only machine the course's rollout differs from the saved one by at most 2e-15 m over its 60
steps. A change meant to alter the physics moves the numbers by far more."""

import numpy as np
from reference_rollouts import PATH, all_rollouts


def test_rollouts_are_the_saved_ones_on_both_paths(monkeypatch):
    saved = np.load(PATH)
    monkeypatch.setenv("IPE_GYM_NATIVE", "1")
    native = all_rollouts()
    monkeypatch.setenv("IPE_GYM_NATIVE", "0")
    python_loop = all_rollouts()
    assert sorted(native) == sorted(python_loop) == sorted(saved.files)
    for key in saved.files:
        np.testing.assert_array_equal(python_loop[key], native[key], err_msg=key)
        if saved[key].dtype.kind == "f":
            np.testing.assert_allclose(native[key], saved[key], rtol=1e-9, atol=1e-12, err_msg=key)
        else:
            np.testing.assert_array_equal(native[key], saved[key], err_msg=key)
