"""lib.lq: the exact cost of a linear feedback against hand computation, rollout and the Riccati formula."""

from __future__ import annotations

import numpy as np
import pytest

from lib import lqr
from lib.lq import linear_feedback_cost


def test_one_stage_scalar_cost_by_hand():
    # cost = q s0^2 + rho L^2 s0^2 + qK ((a - L)^2 s0^2 + w) with b = 1
    a, q, rho, qK, L, s0, w = 1.5, 2.0, 0.5, 3.0, 0.8, 1.2, 0.1
    by_hand = q * s0**2 + rho * L**2 * s0**2 + qK * ((a - L) ** 2 * s0**2 + w)
    cost = linear_feedback_cost([[a]], [[1.0]], [[q]], [[rho]], [[[L]]], [s0], W=[[w]], Q_final=[[qK]])
    assert cost == pytest.approx(by_hand, rel=1e-14)


def test_without_noise_it_is_the_cost_of_the_rolled_out_closed_loop():
    rng = np.random.default_rng(0)
    A, B = rng.normal(size=(3, 3)) * 0.6, rng.normal(size=(3, 2))
    Q, R = np.diag([1.0, 0.5, 2.0]), np.diag([0.3, 0.7])
    gains, s0 = rng.normal(size=(6, 2, 3)) * 0.3, rng.normal(size=3)
    s, rollout = s0.copy(), 0.0
    for L in gains:
        u = -L @ s
        rollout += s @ Q @ s + u @ R @ u
        s = A @ s + B @ u
    rollout += s @ Q @ s
    assert linear_feedback_cost(A, B, Q, R, gains, s0) == pytest.approx(rollout, rel=1e-12)


def test_riccati_gains_under_noise_cost_s0_S0_s0_plus_the_trace_terms():
    A, B = np.array([[1.0, 0.05], [0.49, 1.0]]), np.array([[0.0], [0.05]])
    Q, R, W = np.diag([1.0, 0.1]), np.array([[0.01]]), np.diag([0.0, 0.05**2])
    gains, S = lqr(A, B, Q, R, 30)
    s0 = np.array([0.2, -0.5])
    exact = s0 @ S[0] @ s0 + sum(np.trace(S[t] @ W) for t in range(1, 31))
    assert linear_feedback_cost(A, B, Q, R, gains, s0, W=W) == pytest.approx(exact, rel=1e-12)


def test_sampled_noisy_costs_average_to_the_exact_cost():
    A, B, Q, R = np.array([[1.1]]), np.array([[1.0]]), np.array([[1.0]]), np.array([[0.5]])
    gains, W, s0 = np.full((5, 1, 1), 0.6), np.array([[0.04]]), np.array([1.0])
    rng = np.random.default_rng(3)
    n = 200_000
    s, total = np.full(n, 1.0), np.zeros(n)
    for L in gains[:, 0, 0]:
        u = -L * s
        total += s**2 + 0.5 * u**2
        s = 1.1 * s + u + 0.2 * rng.standard_normal(n)
    total += s**2
    se = total.std(ddof=1) / np.sqrt(n)
    assert abs(total.mean() - linear_feedback_cost(A, B, Q, R, gains, s0, W=W)) < 4 * se


def test_gains_of_the_wrong_shape_are_named():
    with pytest.raises(ValueError, match=r"gains must have shape \(K, 1, 2\)"):
        linear_feedback_cost(np.eye(2), np.ones((2, 1)), np.eye(2), np.eye(1), np.zeros((3, 2, 1)), np.zeros(2))
