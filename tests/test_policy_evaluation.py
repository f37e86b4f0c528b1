"""lib.policy_evaluation: values of fixed policy tables against enumeration of every path."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from lib.policy_evaluation import policy_table_values, sample_policy_table_costs, tail_values_forward

P = np.array(
    [
        [[0.7, 0.3, 0.0], [0.1, 0.6, 0.3]],
        [[0.0, 0.5, 0.5], [0.2, 0.2, 0.6]],
        [[0.0, 0.0, 1.0], [0.4, 0.0, 0.6]],
    ]
)
COST = np.array([[1.0, 2.0], [0.5, 3.0], [0.0, 0.25]])
TERMINAL = np.array([4.0, 1.0, -2.0])
POLICY = np.array([[0, 1, 1], [1, 0, 0], [1, 1, 0], [0, 0, 1]])


def enumerated_values(policy):
    """V^pi_t(s) as a sum over every path s_t, ..., s_K of its probability times its cost."""
    K, n_s = policy.shape
    V = np.zeros((K + 1, n_s))
    for t in range(K + 1):
        for s in range(n_s):
            for rest in itertools.product(range(n_s), repeat=K - t):
                path = (s, *rest)
                prob, total = 1.0, 0.0
                for k, (x, y) in enumerate(itertools.pairwise(path)):
                    a = policy[t + k, x]
                    prob *= P[x, a, y]
                    total += COST[x, a]
                V[t, s] += prob * (total + TERMINAL[path[-1]])
    return V


def test_backward_values_equal_the_sum_over_all_paths():
    assert np.allclose(policy_table_values(P, COST, POLICY, TERMINAL), enumerated_values(POLICY), atol=1e-13)


def test_forward_values_equal_the_sum_over_all_paths():
    assert np.allclose(tail_values_forward(P, COST, POLICY, TERMINAL), enumerated_values(POLICY), atol=1e-13)


def test_the_last_row_is_the_terminal_cost_and_zero_stages_give_it_back():
    V = policy_table_values(P, COST, np.zeros((0, 3), dtype=int), TERMINAL)
    assert V.shape == (1, 3)
    assert np.array_equal(V[0], TERMINAL)


def test_one_stage_by_hand():
    V = policy_table_values(P, COST, np.array([[1, 0, 1]]), TERMINAL)
    by_hand = [2.0 + 0.1 * 4 + 0.6 * 1 + 0.3 * -2, 0.5 + 0.5 * 1 + 0.5 * -2, 0.25 + 0.4 * 4 + 0.6 * -2]
    assert np.allclose(V[0], by_hand)


def test_sampled_costs_average_to_the_exact_value():
    rng = np.random.default_rng(0)
    costs = sample_policy_table_costs(P, COST, POLICY, 0, 200_000, rng, TERMINAL)
    exact = enumerated_values(POLICY)[0, 0]
    se = costs.std(ddof=1) / np.sqrt(costs.size)
    assert abs(costs.mean() - exact) < 4 * se


def test_sampled_costs_on_a_deterministic_chain_are_exact():
    det = np.zeros((3, 1, 3))
    det[[0, 1, 2], 0, [1, 2, 2]] = 1.0
    table = np.zeros((2, 3), dtype=int)
    costs = sample_policy_table_costs(det, COST[:, :1], table, 0, 5, np.random.default_rng(1), TERMINAL)
    assert np.array_equal(costs, np.full(5, 1.0 + 0.5 - 2.0))


def test_bad_policy_tables_are_named():
    with pytest.raises(ValueError, match="policy must be an integer table of shape"):
        policy_table_values(P, COST, np.zeros(3, dtype=int))
    with pytest.raises(ValueError, match="policy entries must be actions 0..1"):
        policy_table_values(P, COST, np.full((1, 3), 2))
    with pytest.raises(ValueError, match="x0 must be a state"):
        sample_policy_table_costs(P, COST, POLICY, 3, 1, np.random.default_rng(0))
    with pytest.raises(TypeError, match="rng must be a numpy.random.Generator"):
        sample_policy_table_costs(P, COST, POLICY, 0, 1, 0)
