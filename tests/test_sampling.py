"""Tests of :mod:`lib._sampling`, the inverse-CDF draw of one MDP step, against the definition.

The guide-table search must return exactly the inverse CDF (the first outcome whose cumulative
probability exceeds ``u``), at random points and at every breakpoint, and the step table must
list exactly the pairs ``(a, s')`` of positive joint probability.
"""

from __future__ import annotations

import numpy as np
from _enumerate import random_mdp
from hypothesis import example, given, settings
from hypothesis import strategies as st

from lib._sampling import StepTable, draw, guide_table, scaled_cdf, step_table

S, A = 3, 2


@st.composite
def crowded_rows(draw):
    """Probability rows with zeros, ties and clusters of tiny probabilities that share one guide cell."""
    n_rows = draw(st.integers(1, 4))
    k = draw(st.integers(1, 12))
    weights = st.one_of(st.just(0.0), st.floats(1e-12, 1e-6), st.floats(1e-3, 1.0))
    rows = np.array(draw(st.lists(st.lists(weights, min_size=k, max_size=k), min_size=n_rows, max_size=n_rows)))
    rows[:, 0] += rows.sum(axis=1) == 0
    return rows / rows.sum(axis=1, keepdims=True)


@settings(max_examples=200, deadline=None)
@given(crowded_rows(), st.integers(0, 2**32 - 1))
@example(np.array([[0.5, 1e-9, 1e-9, 0.0, 1e-9, 0.5 - 3e-9]]), 0)
def test_guide_table_draw_is_the_exact_inverse_cdf(rows, seed):
    """``draw`` returns the first outcome with cumulative probability above ``u``, at every breakpoint too."""
    cdf = scaled_cdf(rows)
    guide, cells, rounds = guide_table(cdf)
    table = StepTable(cdf.ravel(), guide, cells, rounds, action=None, next_state=None)
    edges = np.concatenate([cdf.ravel(), np.arange(cells) / cells])
    u = np.concatenate([np.random.default_rng(seed).random(200), edges, np.nextafter(edges, -1.0)])
    u = u[(u >= 0) & (u < 1)]
    for s in range(rows.shape[0]):
        expected = s * rows.shape[1] + (u[:, None] >= cdf[s]).sum(axis=1)
        np.testing.assert_array_equal(draw(table, np.full(u.size, s), u), expected)
        assert np.all(rows[s][expected - s * rows.shape[1]] > 0)


def test_guide_table_counts_the_rounds_a_crowded_cell_needs():
    """Three tiny outcomes inside one of the 128 cells need at least three comparisons after the guide's start."""
    _, cells, rounds = guide_table(scaled_cdf(np.array([[0.5, 1e-9, 1e-9, 0.0, 1e-9, 0.5 - 3e-9]])))
    assert cells == 128 and rounds >= 3


def test_step_table_pairs_have_the_joint_probabilities_of_policy_and_kernel():
    """Row s of the joint table lists every (a, s') with probability π(a | s) P(s' | s, a) > 0, and only those."""
    rng = np.random.default_rng(3)
    mdp = random_mdp(rng, absorbing=(2,))
    P = mdp.P.copy()
    P[0, 1] = [0.0, 1.0, 0.0]
    pi = np.array([[0.25, 0.75], [1.0, 0.0], [0.5, 0.5]])
    table = step_table(P, pi)
    k = table.cdf.size // S
    probs = np.diff(table.cdf.reshape(S, k), axis=1, prepend=0.0)
    for s in range(S):
        row = slice(s * k, (s + 1) * k)
        pairs = zip(table.action[row], table.next_state[row], probs[s], strict=True)
        found = {(int(a), int(s2)): p for a, s2, p in pairs if p > 0}
        expected = {(a, s2): pi[s, a] * P[s, a, s2] for a in range(A) for s2 in range(S) if pi[s, a] * P[s, a, s2] > 0}
        assert found.keys() == expected.keys()
        np.testing.assert_allclose([found[key] for key in expected], list(expected.values()), rtol=1e-12)
