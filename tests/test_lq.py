"""lib.lq: feedback costs and the open-loop optimum, against hand computation, rollouts and exact solutions."""

from __future__ import annotations

import numpy as np
import pytest

from lib import lqr
from lib.evidence import central_differences
from lib.lq import linear_feedback_cost, open_loop_optimum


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


def rollout_cost(A, B, Q, R, Q_final, s0, inputs):
    """J(U) = sum_t (s_t' Q s_t + u_t' R u_t) + s_K' Q_K s_K, by simulating the system."""
    s, total = np.asarray(s0, float), 0.0
    for u in np.asarray(inputs, float):
        total += s @ Q @ s + u @ R @ u
        s = A @ s + B @ u
    return total + s @ Q_final @ s


def test_one_stage_scalar_optimum_in_closed_form():
    # J(u) = q s0^2 + r u^2 + qK (a s0 + b u)^2 is least at u* = -qK a b s0 / (r + qK b^2)
    a, b, q, r, qK, s0 = 1.5, 0.4, 2.0, 0.5, 3.0, 1.2
    u_star = -qK * a * b * s0 / (r + qK * b**2)
    J_star = q * s0**2 + qK * a**2 * s0**2 * r / (r + qK * b**2)
    inputs, cost = open_loop_optimum([[a]], [[b]], [[q]], [[r]], 1, [s0], Q_final=[[qK]])
    assert inputs.shape == (1, 1)
    assert inputs[0, 0] == pytest.approx(u_star, rel=1e-13)
    assert cost == pytest.approx(J_star, rel=1e-13)


def two_input_problem():
    rng = np.random.default_rng(7)
    A, B = rng.normal(size=(3, 3)) * 0.7, rng.normal(size=(3, 2))
    Q, R, Q_final = np.diag([1.0, 0.5, 2.0]), np.array([[0.4, 0.1], [0.1, 0.3]]), np.diag([3.0, 1.0, 0.5])
    return A, B, Q, R, Q_final, rng.normal(size=3)


def test_the_gradient_of_the_cost_vanishes_at_the_optimum_and_every_perturbation_costs_more():
    A, B, Q, R, Q_final, s0 = two_input_problem()
    inputs, cost = open_loop_optimum(A, B, Q, R, 6, s0, Q_final=Q_final)
    assert inputs.shape == (6, 2)

    def J(U):
        return rollout_cost(A, B, Q, R, Q_final, s0, U)

    assert cost == pytest.approx(J(inputs), rel=1e-12)
    assert np.abs(central_differences(J, inputs, eps=1e-5)).max() < 1e-7
    # the wrong candidate U = 0 has a gradient far from zero, so the test above can fail
    assert np.abs(central_differences(J, np.zeros_like(inputs), eps=1e-5)).max() > 1e-2
    rng = np.random.default_rng(8)
    for _ in range(50):
        assert J(inputs + 1e-3 * rng.normal(size=inputs.shape)) > cost


def test_rational_problem_matches_the_exact_solution_of_grad_J_equal_zero():
    # SymPy solves dJ/dU = 0 in exact rational arithmetic for a 2-state, 2-input, 2-stage problem.
    import sympy as sp

    A = sp.Matrix([[1, sp.Rational(1, 2)], [sp.Rational(-1, 3), 1]])
    B = sp.Matrix([[1, 0], [sp.Rational(1, 4), 2]])
    Q, R = sp.diag(2, 1), sp.Matrix([[1, sp.Rational(1, 5)], [sp.Rational(1, 5), sp.Rational(1, 2)]])
    Q_final, s0 = sp.diag(3, sp.Rational(1, 2)), sp.Matrix([1, -2])
    U = sp.symbols("u0:4")
    u = [sp.Matrix(U[0:2]), sp.Matrix(U[2:4])]
    s, J = s0, 0
    for u_t in u:
        J += (s.T * Q * s)[0] + (u_t.T * R * u_t)[0]
        s = A * s + B * u_t
    J += (s.T * Q_final * s)[0]
    solution = sp.solve([sp.diff(J, v) for v in U], U, dict=True)[0]
    exact = np.array([[float(solution[v]) for v in U[0:2]], [float(solution[v]) for v in U[2:4]]])
    exact_cost = float(J.subs(solution))

    def f(M):
        return np.array(M.tolist(), dtype=float)

    inputs, cost = open_loop_optimum(f(A), f(B), f(Q), f(R), 2, f(s0)[:, 0], Q_final=f(Q_final))
    np.testing.assert_allclose(inputs, exact, rtol=1e-12)
    assert cost == pytest.approx(exact_cost, rel=1e-12)


def test_only_the_symmetric_part_of_the_weights_matters():
    A, B, Q, R, Q_final, s0 = two_input_problem()
    skew = np.array([[0.0, 0.3, -0.2], [-0.3, 0.0, 0.5], [0.2, -0.5, 0.0]])
    inputs, cost = open_loop_optimum(A, B, Q, R, 4, s0, Q_final=Q_final)
    skewed, skewed_cost = open_loop_optimum(A, B, Q + skew, R + [[0, 0.2], [-0.2, 0]], 4, s0, Q_final=Q_final - skew)
    np.testing.assert_allclose(skewed, inputs, rtol=1e-12, atol=1e-14)
    assert skewed_cost == pytest.approx(cost, rel=1e-12)


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (dict(A=np.ones((2, 3))), r"A must be square, got shape \(2, 3\)"),
        (dict(B=np.ones((3, 1))), r"B must have shape \(2, m\), got shape \(3, 1\)"),
        (dict(Q=np.eye(3)), r"Q must have shape \(2, 2\)"),
        (dict(R=np.eye(2)), r"R must have shape \(1, 1\)"),
        (dict(s0=np.zeros(3)), r"s0 must have shape \(2\)"),
        (dict(Q_final=np.eye(1)), r"Q_final must have shape \(2, 2\)"),
        (dict(s0=[np.nan, 0.0]), r"s0 must be finite"),
        (dict(n_stages=0), r"n_stages must be an integer >= 1, got 0"),
        (dict(R=[[-1.0]]), r"no unique minimum over the inputs: H is not positive definite"),
    ],
)
def test_bad_arguments_are_named(arguments, message):
    good = dict(A=np.eye(2), B=np.ones((2, 1)), Q=np.eye(2), R=np.eye(1), n_stages=3, s0=np.ones(2), Q_final=None)
    with pytest.raises(ValueError, match=message):
        open_loop_optimum(**{**good, **arguments})


def test_a_non_integer_horizon_is_a_type_error():
    with pytest.raises(TypeError, match="n_stages must be an integer"):
        open_loop_optimum(np.eye(2), np.ones((2, 1)), np.eye(2), np.eye(1), 2.5, np.ones(2))
