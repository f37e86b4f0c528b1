r"""Exact and sampled costs of a fixed, possibly time-varying, deterministic policy.

A policy table ``policy[t, s]`` of shape :math:`(K, S)` fixes the action
:math:`\pi_t(s)` at every time :math:`t = 0, \dots, K-1` and state :math:`s`. Its
value-to-go on a finite problem with kernel :math:`P`, stage cost (or reward)
:math:`c(s, a)` and terminal value :math:`c_K` is

.. math::

    V^\pi_t(s) = \mathbb E\Big[\sum_{k=t}^{K-1} c(s_k, \pi_k(s_k)) + c_K(s_K) \;\Big|\; s_t = s\Big],

computed two ways that share no code: backward, by the one-step relation
:math:`V^\pi_t = c_{\pi_t} + P_{\pi_t} V^\pi_{t+1}` from :math:`V^\pi_K = c_K`
(:func:`policy_table_values`), and forward, by pushing the law of the state from
:math:`s_t = s` through :math:`P_{\pi_t}, P_{\pi_{t+1}}, \dots` and adding the expected
costs (:func:`tail_values_forward`). :func:`sample_policy_table_costs` draws realized
total costs, for Monte Carlo checks. Here :math:`c_{\pi_t}(s) = c(s, \pi_t(s))` and
:math:`P_{\pi_t}(s, s') = P(s' \mid s, \pi_t(s))`.
"""

from __future__ import annotations

import numpy as np

from ._checks import as_float_array, as_kernel, check_generator, check_integer

__all__ = ["policy_table_values", "tail_values_forward", "sample_policy_table_costs"]


def _problem(P, cost, policy, terminal):
    P = as_kernel(P)
    n_s, n_a = P.shape[:2]
    cost = as_float_array(cost, "cost", shape=(n_s, n_a))
    table = np.asarray(policy)
    if table.ndim != 2 or table.shape[1] != n_s or not np.issubdtype(table.dtype, np.integer):
        raise ValueError(f"policy must be an integer table of shape (K, {n_s}), got {table.dtype} {table.shape}")
    if table.size and (table.min() < 0 or table.max() >= n_a):
        raise ValueError(f"policy entries must be actions 0..{n_a - 1}")
    terminal = np.zeros(n_s) if terminal is None else as_float_array(terminal, "terminal", shape=(n_s,))
    return P, cost, table.astype(np.intp), terminal


def policy_table_values(P, cost, policy, terminal=None) -> np.ndarray:
    r"""The values-to-go :math:`V^\pi_t(s)` of a policy table, by the backward one-step relation.

    Parameters
    ----------
    P : array_like, shape (S, A, S)
        ``P[s, a, s']`` :math:`= P(s' \mid s, a)`.
    cost : array_like, shape (S, A)
        Stage cost (or reward) :math:`c(s, a)`.
    policy : array_like of int, shape (K, S)
        :math:`\pi_t(s)`; a stationary policy is the same row repeated.
    terminal : array_like, shape (S,), optional
        :math:`c_K`; zero by default.

    Returns
    -------
    numpy.ndarray, shape (K + 1, S)
        :math:`V^\pi_0, \dots, V^\pi_K`.
    """
    P, cost, table, terminal = _problem(P, cost, policy, terminal)
    rows = np.arange(P.shape[0])
    V = np.empty((table.shape[0] + 1, P.shape[0]))
    V[-1] = terminal
    for t in range(table.shape[0] - 1, -1, -1):
        V[t] = cost[rows, table[t]] + P[rows, table[t]] @ V[t + 1]
    return V


def tail_values_forward(P, cost, policy, terminal=None) -> np.ndarray:
    r"""The same :math:`V^\pi_t(s)`, by propagating the law of the state forward from each :math:`(t, s)`.

    From :math:`s_t = s` the law of :math:`s_k` is row :math:`s` of
    :math:`P_{\pi_t} P_{\pi_{t+1}} \cdots P_{\pi_{k-1}}`; the expected cost adds
    that law times :math:`c_{\pi_k}` for :math:`k = t, \dots, K-1`, and times
    :math:`c_K` at the end. Cost :math:`O(K^2 S^3)`: meant for checking.

    Parameters and returns as in :func:`policy_table_values`.
    """
    P, cost, table, terminal = _problem(P, cost, policy, terminal)
    n_s, K = P.shape[0], table.shape[0]
    rows = np.arange(n_s)
    tails = np.empty((K + 1, n_s))
    for t in range(K + 1):
        law, total = np.eye(n_s), np.zeros(n_s)
        for pi_k in table[t:]:
            total += law @ cost[rows, pi_k]
            law = law @ P[rows, pi_k]
        tails[t] = total + law @ terminal
    return tails


def sample_policy_table_costs(P, cost, policy, x0: int, n: int, rng: np.random.Generator, terminal=None) -> np.ndarray:
    r"""Realized total costs :math:`\sum_{t<K} c(s_t, \pi_t(s_t)) + c_K(s_K)` of ``n`` runs from :math:`s_0 = x_0`.

    The next state is drawn by inverting the cumulative distribution of
    :math:`P(\cdot \mid s_t, \pi_t(s_t))` at a uniform number from ``rng``.

    Parameters
    ----------
    P, cost, policy, terminal
        As in :func:`policy_table_values`.
    x0 : int
        The start state.
    n : int
        Number of runs, >= 1.
    rng : numpy.random.Generator

    Returns
    -------
    numpy.ndarray, shape (n,)
    """
    P, cost, table, terminal = _problem(P, cost, policy, terminal)
    n_s = P.shape[0]
    x0 = check_integer(x0, "x0")
    if x0 >= n_s:
        raise ValueError(f"x0 must be a state 0..{n_s - 1}, got {x0}")
    n = check_integer(n, "n", minimum=1)
    rng = check_generator(rng)
    cdf = np.cumsum(P, axis=2)
    x = np.full(n, x0)
    total = np.zeros(n)
    for pi_t in table:
        a = pi_t[x]
        total += cost[x, a]
        x = np.minimum((rng.random(n)[:, None] > cdf[x, a]).sum(axis=1), n_s - 1)
    return total + terminal[x]
