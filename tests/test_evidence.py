"""lib.evidence: checks that fail, finite differences and the two tests, against exact answers."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from lib import evidence


def test_check_prints_the_claim_and_wraps_long_claims(capsys):
    evidence.check(True, "short claim")
    evidence.check(np.bool_(True), "word " * 30)
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "check passed: short claim"
    assert all(len(line) <= evidence.WIDTH for line in lines)
    assert lines[2].startswith("    word")


def test_check_writes_its_wrapped_line_in_one_piece(monkeypatch):
    writes = []

    class Recorder:
        def write(self, text):
            writes.append(text)

        def flush(self):
            pass

    monkeypatch.setattr(sys, "stdout", Recorder())
    evidence.check(True, "word " * 30)
    assert len(writes) == 1
    assert writes[0].endswith("\n") and writes[0].count("\n") == 3


def test_check_raises_with_the_claim_when_the_condition_fails():
    with pytest.raises(AssertionError, match="two is three"):
        evidence.check(2 == 3, "two is three")


def test_check_refuses_an_array_condition():
    with pytest.raises(TypeError, match="condition must be a bool"):
        evidence.check(np.array([True, True]), "an array is not a verdict")


def test_central_differences_of_a_polynomial_map_are_its_jacobian():
    def f(x):
        return np.array([x[0] ** 2 * x[1], np.sin(x[1]) + 3 * x[0]])

    x = np.array([0.7, -1.3])
    exact = np.array([[2 * x[0] * x[1], x[0] ** 2], [3.0, np.cos(x[1])]])
    assert np.allclose(evidence.central_differences(f, x), exact, atol=1e-8)


def test_central_differences_keep_the_shape_of_a_matrix_argument():
    x = np.arange(6.0).reshape(2, 3)
    grad = evidence.central_differences(lambda m: np.sum(m**3), x)
    assert grad.shape == (2, 3)
    assert np.allclose(grad, 3 * x**2, atol=1e-6)


def test_central_differences_are_exact_for_a_quadratic_up_to_rounding():
    a = np.array([[2.0, 1.0], [1.0, 3.0]])
    x = np.array([0.4, -0.2])
    grad = evidence.central_differences(lambda v: v @ a @ v, x, eps=1e-3)
    assert np.allclose(grad, 2 * a @ x, atol=1e-10)


def test_directional_difference_is_the_gradient_along_the_direction():
    x, d = np.array([1.0, 2.0]), np.array([0.5, -1.0])
    slope = evidence.directional_difference(lambda v: v[0] * v[1] ** 2, x, d)
    assert math.isclose(slope, 0.5 * 4.0 + (-1.0) * 4.0, abs_tol=1e-8)


def test_directional_difference_names_a_direction_of_the_wrong_shape():
    with pytest.raises(ValueError, match="direction must have shape"):
        evidence.directional_difference(np.sum, np.zeros(2), np.zeros(3))


def test_chi_square_statistic_and_p_value_of_a_hand_example():
    # X^2 = (10-20)^2/20 + (30-20)^2/20 = 10 on 1 degree of freedom: p = erfc(sqrt(5)).
    result = evidence.chi_square_test([10, 30], [20.0, 20.0])
    assert result.statistic == pytest.approx(10.0)
    assert result.dof == 1
    assert result.p_value == pytest.approx(math.erfc(math.sqrt(5.0)), rel=1e-12)
    assert result.pooled == 0


def test_chi_square_with_two_degrees_of_freedom_has_p_exp_minus_half_x():
    result = evidence.chi_square_test([12, 20, 28], [20.0, 20.0, 20.0])
    assert result.statistic == pytest.approx(6.4)
    assert result.p_value == pytest.approx(math.exp(-3.2), rel=1e-12)


def test_chi_square_pools_cells_with_small_expected_counts():
    result = evidence.chi_square_test([50, 46, 2, 2], [48.0, 48.0, 2.0, 2.0])
    assert result.pooled == 2
    assert result.dof == 2
    assert result.statistic == pytest.approx(4 / 48 + 4 / 48 + 0.0)


def test_chi_square_rejects_counts_drawn_from_another_law():
    rng = np.random.default_rng(0)
    p_true, p_wrong = np.array([0.5, 0.3, 0.2]), np.array([0.4, 0.4, 0.2])
    counts = np.bincount(rng.choice(3, size=5000, p=p_true), minlength=3)
    assert evidence.chi_square_test(counts, 5000 * p_true).p_value > 1e-3
    assert evidence.chi_square_test(counts, 5000 * p_wrong).p_value < 1e-12


def test_chi_square_names_totals_that_differ():
    with pytest.raises(ValueError, match="same total"):
        evidence.chi_square_test([1, 2], [1.0, 1.0])


def test_binomial_pmf_matches_the_binomial_formula():
    n, p = 7, 0.3
    exact = [math.comb(n, k) * p**k * (1 - p) ** (n - k) for k in range(n + 1)]
    assert np.allclose(evidence.binomial_pmf(n, p), exact, rtol=1e-13, atol=0)


def test_binomial_acceptance_region_of_a_fair_coin_by_hand():
    # Bin(10, 1/2): P(X <= 1) = 11/1024 > 0.005 >= P(X = 0) = 1/1024, so at alpha = 0.01 the region is [1, 9].
    assert evidence.binomial_acceptance(10, 0.5, alpha=0.01) == (1, 9)
    # at alpha = 0.05: P(X <= 1) = 11/1024 <= 0.025 < P(X <= 2) = 56/1024, so [2, 8].
    assert evidence.binomial_acceptance(10, 0.5, alpha=0.05) == (2, 8)


def test_binomial_acceptance_tails_are_at_most_alpha_half_and_maximal():
    n, p, alpha = 60, 0.95, 0.01
    lo, hi = evidence.binomial_acceptance(n, p, alpha)
    pmf = evidence.binomial_pmf(n, p)
    assert pmf[:lo].sum() <= alpha / 2 < pmf[: lo + 1].sum()
    assert pmf[hi + 1 :].sum() <= alpha / 2 < pmf[hi:].sum()


def test_binomial_acceptance_names_a_bad_alpha():
    with pytest.raises(ValueError, match="alpha must lie in"):
        evidence.binomial_acceptance(10, 0.5, alpha=0.0)
