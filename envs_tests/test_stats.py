"""The ASO test against the reference implementation and its own properties."""

import warnings

import numpy as np
import pytest

from ipe_gym.stats import aso, aso_matrix, corrected_confidence, violation_ratio


def test_agrees_with_deepsig_within_bootstrap_noise():
    deepsig = pytest.importorskip("deepsig")
    rng = np.random.default_rng(7)
    for shift in (0.005, 0.012, -0.004):
        a, b = rng.normal(0.8 + shift, 0.03, 120), rng.normal(0.8, 0.03, 120)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            reference = deepsig.aso(a, b, num_bootstrap_iterations=300, seed=3, show_progress=False)
        ours = aso(a, b, num_bootstrap=1000, seed=3)
        assert ours == pytest.approx(reference, abs=0.06), shift


def test_domination_extremes_symmetry_and_bonferroni():
    rng = np.random.default_rng(0)
    b = rng.normal(0.75, 0.05, 200)
    assert aso(b + 0.3, b, seed=1) == 0.0  # A is always better
    # always worse: (T - 1) / T, as the reference leaves the first grid point out of the violation
    assert aso(b - 0.3, b, seed=1) == pytest.approx(198 / 199, abs=1e-3)
    a = rng.normal(0.76, 0.05, 200)
    # both directions together cover W2 except the first grid point, where both quantiles are
    # the sets' minima: eps(A, B) + eps(B, A) = 1 - that point's share of W2^2
    t = np.arange(0.005, 1, 0.005)
    index = np.clip(np.ceil(200 * t).astype(int) - 1, 0, 199)
    gap = np.sort(b)[index] - np.sort(a)[index]
    assert violation_ratio(a, b) + violation_ratio(b, a) == pytest.approx(1 - gap[0] ** 2 / np.sum(gap**2))
    assert aso(a, b, num_comparisons=15, seed=2) >= aso(a, b, num_comparisons=1, seed=2)
    assert aso(a, b, seed=5) == aso(a, b, seed=5)


def test_hand_computed_violation_ratio():
    # A = {1, 2, 3}, B = {0, 4, 5} on the grid t = 0.005 .. 0.995 (199 points): for t <= 1/3
    # (66 points) A is better by 1; for 1/3 < t <= 2/3 (67 points) and t > 2/3 (66 points) B is
    # better by 2. W2^2 = (66 + 67 * 4 + 66 * 4) dt, the violation (67 + 66) * 4 dt: 532 / 598.
    assert violation_ratio([1.0, 2.0, 3.0], [0.0, 4.0, 5.0]) == pytest.approx(532 / 598)


def test_never_touches_numpys_global_random_state():
    np.random.seed(123)
    before = np.random.get_state()[1].copy()
    aso(np.linspace(0, 1, 50), np.linspace(0.1, 1.1, 50), seed=None)
    np.testing.assert_array_equal(np.random.get_state()[1], before)


def test_matrix_and_errors():
    rng = np.random.default_rng(4)
    scores = {"I1": rng.normal(0.75, 0.05, 100), "I4": rng.normal(0.93, 0.01, 100), "I6": rng.normal(0.9, 0.02, 100)}
    names, matrix = aso_matrix(scores, num_bootstrap=500, seed=0)
    assert names == ["I1", "I4", "I6"] and np.isnan(np.diag(matrix)).all()
    assert matrix[1, 0] < 0.2 and matrix[0, 1] > 0.8  # I4 dominates I1, not the other way round
    with pytest.raises(ValueError, match="non-empty"):
        aso([], [1.0])
    with pytest.raises(ValueError, match="finite"):
        aso([np.nan], [1.0])
    with pytest.raises(ValueError, match="num_comparisons"):
        aso([1.0], [1.0], num_comparisons=0)


def test_bonferroni_is_alpha_over_m_and_deepsig_rule_is_an_option():
    # the definition: m tests, each at alpha / m
    assert corrected_confidence(0.95, 15) == pytest.approx(1 - 0.05 / 15)
    assert corrected_confidence(0.95, 15, "deepsig") == pytest.approx(0.95 + 0.05 / 15)
    assert corrected_confidence(0.95, 2) == pytest.approx(
        corrected_confidence(0.95, 2, "deepsig")
    )  # equal at m = 2 only
    assert corrected_confidence(0.95, 1) == 0.95
    rng = np.random.default_rng(11)
    a, b = rng.normal(0.805, 0.03, 150), rng.normal(0.8, 0.03, 150)
    # same seed, same bootstrap: the corrected test is the uncorrected one at the corrected confidence
    assert aso(a, b, num_comparisons=15, seed=4) == aso(a, b, confidence_level=1 - 0.05 / 15, seed=4)
    assert aso(a, b, num_comparisons=15, seed=4, correction="deepsig") == aso(
        a, b, confidence_level=0.95 + 0.05 / 15, seed=4
    )
    # Bonferroni is the stricter one for m > 2: a larger eps_min, i.e. harder to claim dominance
    assert aso(a, b, num_comparisons=15, seed=4) > aso(a, b, num_comparisons=15, seed=4, correction="deepsig")
    names, strict = aso_matrix({"A": a, "B": b, "C": b + 0.002}, num_bootstrap=300, seed=1)
    _, loose = aso_matrix({"A": a, "B": b, "C": b + 0.002}, num_bootstrap=300, seed=1, correction="deepsig")
    off = ~np.eye(3, dtype=bool)
    assert np.all(strict[off] >= loose[off]) and np.any(strict[off] > loose[off])
    with pytest.raises(ValueError, match="correction"):
        aso(a, b, num_comparisons=3, correction="holm")


def test_both_corrections_agree_with_deepsig_at_their_own_confidence():
    deepsig = pytest.importorskip("deepsig")
    rng = np.random.default_rng(9)
    a, b = rng.normal(0.806, 0.03, 150), rng.normal(0.8, 0.03, 150)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # deepsig's own rule for 15 comparisons, and true Bonferroni passed to deepsig as a confidence
        reference_rule = deepsig.aso(
            a, b, num_comparisons=15, num_bootstrap_iterations=300, seed=3, show_progress=False
        )
        reference_bonferroni = deepsig.aso(
            a, b, confidence_level=1 - 0.05 / 15, num_bootstrap_iterations=300, seed=3, show_progress=False
        )
    assert aso(a, b, num_comparisons=15, seed=3, correction="deepsig") == pytest.approx(reference_rule, abs=0.06)
    assert aso(a, b, num_comparisons=15, seed=3) == pytest.approx(reference_bonferroni, abs=0.06)
    assert reference_bonferroni > reference_rule  # deepsig agrees that alpha / m is the stricter test
