"""Tests of :mod:`lib.dp` against hand-computed values, brute force and closed forms.

* Two-state problems solved by hand; the deterministic gridworld, whose optimal value
  is γ^(d − 1) at Manhattan distance d from the goal.
* backward_recursion against the best of all deterministic time-varying Markov
  policies, each evaluated exactly; value_iteration against backward_recursion with
  a long horizon, and against an exact evaluation (I − γ P_π) V = r_π of its own greedy
  policy, which no single-state deviation improves.
* FrozenLake-v1 through from_gymnasium: on the deterministic map the best of all
  action sequences, simulated on Gymnasium's own table; on the slippery map an
  expectimax search of that table.
* lqr against the scalar Riccati recursion written out and against minimizing the
  cost over the whole input sequence by least squares.
"""

from __future__ import annotations

import functools
import itertools

import gymnasium as gym
import numpy as np
import pytest
from _enumerate import random_mdp

from lib import FiniteMDP, backward_recursion, gridworld, lqr, value_iteration
from lib.lq import open_loop_optimum

# a two-state problem: action 0 stays, action 1 switches
P2 = np.array([[[1.0, 0.0], [0.0, 1.0]], [[0.0, 1.0], [1.0, 0.0]]])
R2 = np.array([[0.0, 1.0], [2.0, 0.0]])


# --- hand-computed values -------------------------------------------------------------


def test_backward_recursion_two_states_by_hand():
    # V_2 = 0; V_1 = (max(0, 1), max(2, 0)) = (1, 2); V_0 = (max(0 + 1, 1 + 2), max(2 + 2, 0 + 1)) = (3, 4)
    V, pi = backward_recursion(P2, R2, 2)
    np.testing.assert_array_equal(V, [[3.0, 4.0], [1.0, 2.0], [0.0, 0.0]])
    np.testing.assert_array_equal(pi, [[1, 0], [1, 0]])
    # terminal (10, 0): V_1 = (max(0 + 10, 1 + 0), max(2 + 0, 0 + 10)) = (10, 10); V_0 = (11, 12)
    V, pi = backward_recursion(P2, R2, 2, terminal=[10.0, 0.0])
    np.testing.assert_array_equal(V, [[11.0, 12.0], [10.0, 10.0], [10.0, 0.0]])
    np.testing.assert_array_equal(pi, [[1, 0], [0, 1]])
    # minimizing cost: V_1 = (0, 0) with (stay, switch); V_0 = (0, 0)
    V, pi = backward_recursion(P2, R2, 2, minimize=True)
    np.testing.assert_array_equal(V, np.zeros((3, 2)))
    np.testing.assert_array_equal(pi, [[0, 1], [0, 1]])
    # discounted, γ = 0.5: V_1 = (1, 2); V_0 = (max(0.5, 1 + 1), max(2 + 1, 0.5)) = (2, 3)
    V, _ = backward_recursion(P2, R2, 2, gamma=0.5)
    np.testing.assert_array_equal(V[0], [2.0, 3.0])


def test_backward_recursion_with_zero_stages_returns_the_terminal_value():
    V, pi = backward_recursion(P2, R2, 0, terminal=[1.0, -1.0])
    np.testing.assert_array_equal(V, [[1.0, -1.0]])
    assert pi.shape == (0, 2)


def test_value_iteration_two_states_by_hand():
    # γ = 1/2: staying in state 1 gives 2 / (1 − γ) = 4; from state 0 switch: 1 + γ · 4 = 3
    V, pi, n_iter = value_iteration(P2, R2, 0.5)
    np.testing.assert_allclose(V, [3.0, 4.0], atol=1e-10)
    np.testing.assert_array_equal(pi, [1, 0])
    assert n_iter > 10
    # minimizing: stay in 0 at cost 0 forever, from 1 switch at cost 0
    V, pi, _ = value_iteration(P2, R2, 0.5, minimize=True)
    np.testing.assert_allclose(V, [0.0, 0.0], atol=1e-10)
    np.testing.assert_array_equal(pi, [0, 1])


def test_a_stochastic_two_state_problem_by_hand():
    # one action per state: V = r + γ P V  ⇒  V = (I − γ P)⁻¹ r, solved by Cramer's rule
    P = np.array([[[0.5, 0.5]], [[0.25, 0.75]]])
    r = np.array([[1.0], [0.0]])
    g = 0.9
    a, b, c, d = 1 - g * 0.5, -g * 0.5, -g * 0.25, 1 - g * 0.75
    det = a * d - b * c
    V_hand = np.array([d * 1.0, -c * 1.0]) / det
    V, _, _ = value_iteration(P, r, g, tol=1e-12)
    np.testing.assert_allclose(V, V_hand, atol=1e-11)


@pytest.mark.parametrize("gamma", [0.5, 0.9, 0.99])
def test_deterministic_gridworld_values_are_gamma_to_the_distance_minus_one(gamma):
    mdp = gridworld(0.0, gamma=gamma)
    dist = np.array([(3 - s // 4) + (3 - s % 4) for s in range(16)])
    V_hand = np.where(dist > 0, gamma ** (dist - 1.0), 0.0)
    V, pi, _ = value_iteration(mdp.P, mdp.r, gamma, tol=1e-12)
    np.testing.assert_allclose(V, V_hand, atol=1e-11)
    closer = np.array([dist[mdp.P[s, pi[s]].argmax()] == dist[s] - 1 for s in range(15)])
    assert closer.all()
    for K in (5, 6, 10):
        V_K, _ = backward_recursion(mdp.P, mdp.r, K, gamma=gamma)
        np.testing.assert_allclose(V_K[0], np.where((dist > 0) & (dist <= K), V_hand, 0.0), atol=1e-14)


@pytest.mark.parametrize("gamma", [0.5, 0.9])
def test_a_finite_mdp_is_solved_whole_with_its_own_discount(gamma):
    """``value_iteration(mdp)`` and ``backward_recursion(mdp, K)`` give the gridworld's γ^(d − 1)."""
    mdp = gridworld(0.0, gamma=gamma)
    dist = np.array([(3 - s // 4) + (3 - s % 4) for s in range(16)])
    V_hand = np.where(dist > 0, gamma ** (dist - 1.0), 0.0)
    V, pi, _ = value_iteration(mdp, tol=1e-12)
    np.testing.assert_allclose(V, V_hand, atol=1e-11)
    np.testing.assert_array_equal(pi, value_iteration(mdp.P, mdp.r, gamma, tol=1e-12)[1])
    V_K, pi_K = backward_recursion(mdp, 6)
    np.testing.assert_allclose(V_K[0], np.where((dist > 0) & (dist <= 6), V_hand, 0.0), atol=1e-14)
    np.testing.assert_array_equal(pi_K, backward_recursion(mdp.P, mdp.r, 6, gamma=gamma)[1])
    V_cost, _ = backward_recursion(mdp, 6, terminal=np.ones(16), minimize=True)
    np.testing.assert_allclose(V_cost[0], backward_recursion(mdp.P, mdp.r, 6, terminal=np.ones(16),
                                                             gamma=gamma, minimize=True)[0][0])


def test_a_finite_mdp_takes_neither_a_reward_nor_another_discount():
    mdp = gridworld(0.1, gamma=0.9)
    with pytest.raises(TypeError, match="takes no r"):
        backward_recursion(mdp, mdp.r, 3)
    with pytest.raises(ValueError, match="differs from the MDP's discount"):
        backward_recursion(mdp, 3, gamma=0.5)
    with pytest.raises(TypeError, match="give a FiniteMDP alone"):
        value_iteration(mdp, mdp.r, 0.9)
    with pytest.raises(ValueError, match=r"gamma must lie in \(0, 1\)"):
        value_iteration(gridworld(0.1, gamma=1.0))
    with pytest.raises(TypeError, match=r"\(P, r, n_stages\)"):
        backward_recursion(mdp.P, 3)
    with pytest.raises(TypeError, match=r"\(P, r, gamma\)"):
        value_iteration(mdp.P, mdp.r)


# --- brute force ----------------------------------------------------------------------


def _evaluate(P, r, policies, terminal, gamma):
    """V^π_0 of a deterministic time-varying policy π_t(s), by a loop over t and s."""
    V = np.array(terminal, float)
    for pi_t in reversed(policies):
        V = np.array([r[s, pi_t[s]] + gamma * P[s, pi_t[s]] @ V for s in range(len(V))])
    return V


@pytest.mark.parametrize("minimize", [False, True])
@pytest.mark.parametrize("gamma", [1.0, 0.7])
def test_backward_recursion_is_the_best_of_all_markov_policies(minimize, gamma):
    rng = np.random.default_rng(0)
    mdp = random_mdp(rng, 3, 2)
    K = 3
    terminal = rng.standard_normal(3)
    V, pi = backward_recursion(mdp.P, mdp.r, K, terminal=terminal, gamma=gamma, minimize=minimize)
    assert V.shape == (K + 1, 3) and pi.shape == (K, 3)
    values = np.array([
        _evaluate(mdp.P, mdp.r, np.reshape(choice, (K, 3)), terminal, gamma)
        for choice in itertools.product(range(2), repeat=3 * K)
    ])
    best = values.min(axis=0) if minimize else values.max(axis=0)
    np.testing.assert_allclose(V[0], best, atol=1e-13)
    np.testing.assert_allclose(_evaluate(mdp.P, mdp.r, pi, terminal, gamma), V[0], atol=1e-13)
    assert np.ptp(values[:, 0]) > 1e-2


@pytest.mark.parametrize("minimize", [False, True])
def test_value_iteration_agrees_with_a_long_backward_recursion(minimize):
    mdp = random_mdp(np.random.default_rng(1), 5, 3)
    gamma = 0.9
    V, pi, _ = value_iteration(mdp.P, mdp.r, gamma, minimize=minimize)
    V_K, pi_K = backward_recursion(mdp.P, mdp.r, 400, gamma=gamma, minimize=minimize)
    np.testing.assert_allclose(V_K[0], V, atol=1e-9)
    Q = mdp.r + gamma * mdp.P @ V
    np.testing.assert_allclose(Q[np.arange(5), pi_K[0]], V, atol=1e-9)


def _policy_value(P, r, pi, gamma):
    n = len(pi)
    P_pi = P[np.arange(n), pi]
    r_pi = r[np.arange(n), pi]
    return np.linalg.solve(np.eye(n) - gamma * P_pi, r_pi)


def _check_optimal(P, r, V, pi, gamma, tol):
    """V is the exact value of π, and no change of the action in one state improves it anywhere."""
    V_pi = _policy_value(P, r, pi, gamma)
    np.testing.assert_allclose(V, V_pi, atol=tol)
    for s in range(len(pi)):
        for a in range(P.shape[1]):
            deviated = pi.copy()
            deviated[s] = a
            assert np.all(_policy_value(P, r, deviated, gamma) <= V_pi + 1e-12)


def test_value_iteration_greedy_policy_is_optimal_on_a_random_mdp():
    mdp = random_mdp(np.random.default_rng(2), 6, 3)
    V, pi, _ = value_iteration(mdp.P, mdp.r, 0.95, tol=1e-11)
    _check_optimal(mdp.P, mdp.r, V, pi, 0.95, 1e-10)


def test_value_iteration_meets_its_tolerance():
    mdp = random_mdp(np.random.default_rng(3), 6, 3)
    exact, pi, _ = value_iteration(mdp.P, mdp.r, 0.9, tol=1e-12)
    exact = _policy_value(mdp.P, mdp.r, pi, 0.9)
    for tol in (1e-2, 1e-4, 1e-6):
        V, _, n_iter = value_iteration(mdp.P, mdp.r, 0.9, tol=tol)
        assert np.max(np.abs(V - exact)) < tol
    assert n_iter < 300


# --- FrozenLake -----------------------------------------------------------------------


def _frozen_lake(slippery: bool):
    return gym.make("FrozenLake-v1", is_slippery=slippery)


@pytest.mark.parametrize("K", [5, 6, 7])
def test_frozen_lake_deterministic_backward_recursion_is_the_best_action_sequence(K):
    """Every one of the 4^K action sequences, from every non-terminal cell, on Gymnasium's table."""
    env = _frozen_lake(False)
    gamma = 0.9
    mdp = FiniteMDP.from_gymnasium(env, gamma)
    V, _ = backward_recursion(mdp.P, mdp.r, K, gamma=gamma)
    table = env.unwrapped.P
    nxt = np.array([[table[s][a][0][1] for a in range(4)] for s in range(16)])
    rew = np.array([[float(table[s][a][0][2]) for a in range(4)] for s in range(16)])
    done = np.array([[table[s][a][0][3] for a in range(4)] for s in range(16)])
    desc = env.unwrapped.desc.ravel()
    sequences = np.array(list(itertools.product(range(4), repeat=K)))
    for start in np.flatnonzero((desc == b"F") | (desc == b"S")):
        s = np.full(len(sequences), start)
        alive = np.ones(len(sequences), bool)
        ret = np.zeros(len(sequences))
        for t in range(K):
            a = sequences[:, t]
            ret += alive * gamma**t * rew[s, a]
            alive &= ~done[s, a]
            s = nxt[s, a]
        assert V[0, start] == pytest.approx(ret.max(), abs=1e-14)
    assert V[0, 0] == pytest.approx(gamma**5 if K >= 6 else 0.0, abs=1e-14)


def _expectimax(table, s: int, k: int, gamma: float) -> float:
    """max_a Σ_(prob, s', r, done) prob · (r + γ [not done] V(s', k − 1)), straight from Gymnasium's table."""

    @functools.cache
    def value(state: int, stages: int) -> float:
        if stages == 0:
            return 0.0
        return max(
            sum(prob * (rew + (0.0 if done else gamma * value(nxt, stages - 1))) for prob, nxt, rew, done in
                table[state][a])
            for a in table[state]
        )

    return value(s, k)


def test_frozen_lake_slippery_backward_recursion_equals_expectimax_search():
    env = _frozen_lake(True)
    gamma = 0.95
    mdp = FiniteMDP.from_gymnasium(env, gamma)
    table = env.unwrapped.P
    desc = env.unwrapped.desc.ravel()
    for K in (6, 10):
        V, _ = backward_recursion(mdp.P, mdp.r, K, gamma=gamma)
        for s in np.flatnonzero((desc == b"F") | (desc == b"S")):
            assert V[0, s] == pytest.approx(_expectimax(table, int(s), K, gamma), abs=1e-13)
        assert V[0, 0] > 0


def test_frozen_lake_slippery_value_iteration_is_optimal():
    env = _frozen_lake(True)
    gamma = 0.95
    mdp = FiniteMDP.from_gymnasium(env, gamma)
    V, pi, _ = value_iteration(mdp.P, mdp.r, gamma, tol=1e-11)
    _check_optimal(mdp.P, mdp.r, V, pi, gamma, 1e-10)
    V_K, _ = backward_recursion(mdp.P, mdp.r, 800, gamma=gamma)
    np.testing.assert_allclose(V_K[0], V, atol=1e-9)
    desc = env.unwrapped.desc.ravel()
    np.testing.assert_array_equal(V[(desc == b"H") | (desc == b"G")], 0.0)
    assert 0 < V[0] < 1


# --- LQR ------------------------------------------------------------------------------


def test_lqr_scalar_matches_the_riccati_recursion_written_out():
    a, b, q, rr, qf, K = 1.2, 0.5, 2.0, 0.3, 5.0, 6
    gains, S = lqr([[a]], [[b]], [[q]], [[rr]], K, Q_final=[[qf]])
    assert gains.shape == (K, 1, 1) and S.shape == (K + 1, 1, 1)
    s = qf
    for t in range(K - 1, -1, -1):
        L = a * b * s / (rr + b * b * s)
        s_new = q + a * a * s - (a * b * s) ** 2 / (rr + b * b * s)
        assert gains[t, 0, 0] == pytest.approx(L, rel=1e-13)
        assert S[t, 0, 0] == pytest.approx(s_new, rel=1e-13)
        s = s_new
    assert S[K, 0, 0] == qf


@pytest.mark.parametrize(("n", "m"), [(1, 1), (2, 1), (3, 2)])
def test_lqr_cost_and_inputs_equal_the_open_loop_optimum(n, m):
    """lib.lq.open_loop_optimum minimizes over the stacked inputs directly (tested in test_lq.py)."""
    rng = np.random.default_rng(4)
    A = np.eye(n) + 0.3 * rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    M = rng.standard_normal((n, n))
    Q = M @ M.T + 0.1 * np.eye(n)
    R = 0.5 * np.eye(m)
    K = 5
    gains, S = lqr(A, B, Q, R, K)
    for _ in range(3):
        s0 = rng.standard_normal(n)
        u, cost = open_loop_optimum(A, B, Q, R, K, s0)
        assert s0 @ S[0] @ s0 == pytest.approx(cost, rel=1e-10)
        s = s0
        for t in range(K):
            np.testing.assert_allclose(-gains[t] @ s, u[t], rtol=1e-8, atol=1e-10)
            s = A @ s + B @ (-gains[t] @ s)


def test_lqr_one_dimensional_problem_by_grid_search():
    """K = 1: the cost q s² + r u² + q_f (a s + b u)² over a fine grid of u is smallest at u = −L s."""
    a, b, q, rr, qf, s0 = 0.9, 1.0, 1.0, 0.2, 3.0, 1.5
    gains, S = lqr([[a]], [[b]], [[q]], [[rr]], 1, Q_final=[[qf]])
    u = np.linspace(-5, 5, 200_001)
    cost = q * s0**2 + rr * u**2 + qf * (a * s0 + b * u) ** 2
    assert -gains[0, 0, 0] * s0 == pytest.approx(u[cost.argmin()], abs=1e-4)
    assert S[0, 0, 0] * s0**2 == pytest.approx(cost.min(), rel=1e-8)


# --- bad input ------------------------------------------------------------------------


def test_dp_rejects_bad_problems():
    bad = P2.copy()
    bad[0, 0] = [0.7, 0.4]
    with pytest.raises(ValueError, match="P must hold probabilities"):
        backward_recursion(bad, R2, 2)
    neg = P2.copy()
    neg[0, 0] = [1.5, -0.5]
    with pytest.raises(ValueError, match="P must hold probabilities >= 0"):
        value_iteration(neg, R2, 0.9)
    with pytest.raises(ValueError, match="P must have shape"):
        backward_recursion(np.ones((2, 2, 3)) / 3, R2, 2)
    with pytest.raises(ValueError, match="r must have shape"):
        backward_recursion(P2, R2.T[:, :1], 2)
    with pytest.raises(ValueError, match="r must be finite"):
        value_iteration(P2, [[np.nan, 0.0], [0.0, 0.0]], 0.9)
    with pytest.raises(ValueError, match="n_stages"):
        backward_recursion(P2, R2, -1)
    with pytest.raises(ValueError, match="terminal must have shape"):
        backward_recursion(P2, R2, 2, terminal=[1.0])
    with pytest.raises(ValueError, match="gamma must lie in"):
        backward_recursion(P2, R2, 2, gamma=1.5)
    with pytest.raises(ValueError, match="gamma"):
        backward_recursion(P2, R2, 2, gamma=0.0)
    with pytest.raises(ValueError, match=r"gamma must lie in \(0, 1\)"):
        value_iteration(P2, R2, 1.0)
    with pytest.raises(ValueError, match="tol"):
        value_iteration(P2, R2, 0.9, tol=0.0)
    with pytest.raises(RuntimeError, match="did not reach"):
        value_iteration(P2, R2, 0.99, max_iter=3)


def test_lqr_rejects_bad_matrices():
    I2 = np.eye(2)
    with pytest.raises(ValueError, match="A must be square"):
        lqr(np.ones((2, 3)), np.ones((2, 1)), I2, [[1.0]], 3)
    with pytest.raises(ValueError, match="B must have shape"):
        lqr(I2, np.ones((3, 1)), I2, [[1.0]], 3)
    with pytest.raises(ValueError, match="Q must have shape"):
        lqr(I2, np.ones((2, 1)), np.eye(3), [[1.0]], 3)
    with pytest.raises(ValueError, match="R must be positive definite"):
        lqr(I2, np.ones((2, 1)), I2, [[0.0]], 3)
    with pytest.raises(ValueError, match="n_stages"):
        lqr(I2, np.ones((2, 1)), I2, [[1.0]], 0)
    with pytest.raises(ValueError, match="Q_final must have shape"):
        lqr(I2, np.ones((2, 1)), I2, [[1.0]], 3, Q_final=np.eye(3))
    with pytest.raises(ValueError, match="A must be finite"):
        lqr([[np.inf]], [[1.0]], [[1.0]], [[1.0]], 3)
