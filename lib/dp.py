r"""Dynamic programming: the backward recursion, value iteration and the linear-quadratic regulator.

Finite horizon (the principle of optimality). With :math:`K` stages, a stage reward
(or cost) :math:`r(s, a)` and a terminal value :math:`V_K = c_K`,

.. math::

    V_t(s) = \operatorname*{opt}_{a \in A} \Big[ r(s, a) + \gamma \sum_{s'} P(s' \mid s, a)\, V_{t+1}(s') \Big],
    \qquad t = K-1, \dots, 0,

where opt is max for rewards and min for costs; the optimal policy at time
:math:`t` is any :math:`\pi_t(s)` attaining it, so it may depend on :math:`t`.

Infinite horizon with :math:`\gamma < 1`. The Bellman operator
:math:`(TV)(s) = \operatorname{opt}_a [r(s,a) + \gamma \sum_{s'} P(s'\mid s,a) V(s')]` is a
:math:`\gamma`-contraction in the sup norm, so value iteration :math:`V \leftarrow TV`
converges to its unique fixed point :math:`V^*`. Stopping when
:math:`\lVert V_{n+1} - V_n \rVert_\infty < \epsilon (1 - \gamma)/\gamma` guarantees
:math:`\lVert V_{n+1} - V^* \rVert_\infty < \epsilon`.

The linear-quadratic case :math:`s_{t+1} = A s_t + B u_t`, cost
:math:`\sum_t (s_t^\top Q s_t + u_t^\top R u_t) + s_K^\top Q_K s_K`, is one of the few
continuous problems where the recursion has a closed form: :math:`V_t(s) = s^\top S_t s`
with the Riccati recursion of :func:`lqr`.
"""

from __future__ import annotations

from typing import overload

import numpy as np

from ._checks import (
    as_float_array,
    as_kernel,
    as_linear_quadratic,
    check_discount,
    check_integer,
    check_positive,
)
from .mdp import FiniteMDP

__all__ = ["backward_recursion", "value_iteration", "lqr"]


def _problem(P, r, gamma, allow_one: bool) -> tuple[np.ndarray, np.ndarray, float]:
    """``(P, r, gamma)`` checked, from the arrays or from a :class:`~lib.mdp.FiniteMDP` in ``P``.

    With a FiniteMDP, ``r`` is ``None`` and ``gamma``, if given, must be the MDP's own.
    """
    if isinstance(P, FiniteMDP):
        if r is not None:
            raise TypeError("give a FiniteMDP alone, or the arrays P and r, not both")
        if gamma is not None and gamma != P.gamma:
            raise ValueError(f"gamma={gamma} differs from the MDP's discount {P.gamma}; leave gamma out")
        P, r, gamma = P.P, P.r, P.gamma
    elif r is None:
        raise TypeError("give a FiniteMDP, or the arrays P (S, A, S) and r (S, A)")
    P = as_kernel(P)
    r = as_float_array(r, "r", shape=P.shape[:2])
    return P, r, check_discount(1.0 if gamma is None else gamma, allow_one=allow_one)


def _greedy(Q: np.ndarray, minimize: bool) -> tuple[np.ndarray, np.ndarray]:
    if minimize:
        return Q.min(axis=1), Q.argmin(axis=1)
    return Q.max(axis=1), Q.argmax(axis=1)


@overload
def backward_recursion(
    mdp: FiniteMDP, n_stages: int, /, *, terminal=None, minimize: bool = False
) -> tuple[np.ndarray, np.ndarray]: ...


@overload
def backward_recursion(
    P, r, n_stages: int, /, *, terminal=None, gamma: float = 1.0, minimize: bool = False
) -> tuple[np.ndarray, np.ndarray]: ...


def backward_recursion(P, r, n_stages=None, /, *, terminal=None, gamma=None, minimize=False):
    r"""Finite-horizon dynamic programming from :math:`V_K` backwards.

    Called as ``backward_recursion(mdp, n_stages)`` on a :class:`~lib.mdp.FiniteMDP` (its
    kernel, reward and discount), or as ``backward_recursion(P, r, n_stages)`` on arrays, for
    problems that are not MDPs of the lecture's kind (a cost to minimize, a discretized
    pendulum). The lecture's horizon :math:`H` has :math:`K = H + 1` decisions, so
    ``backward_recursion(mdp, H + 1)[0][0]`` is :math:`V^*_0` of :math:`J_H`.

    Parameters
    ----------
    mdp : FiniteMDP
        Gives ``P``, ``r`` and ``gamma``.
    P : array_like, shape (S, A, S)
        Transition kernel ``P[s, a, s']``.
    r : array_like, shape (S, A)
        Stage reward (``minimize=False``) or stage cost (``minimize=True``).
    n_stages : int
        :math:`K \ge 0`, the number of decisions :math:`a_0, \dots, a_{K-1}`.
    terminal : array_like, shape (S,), optional
        :math:`V_K`, the terminal reward or cost :math:`c_K`; zero by default.
    gamma : float
        Discount in :math:`(0, 1]`; 1 by default, the MDP's own with ``mdp``.
    minimize : bool
        Minimize cost instead of maximizing reward.

    Returns
    -------
    V : numpy.ndarray, shape (K + 1, S)
        Optimal values-to-go :math:`V_0, \dots, V_K`.
    policy : numpy.ndarray of int, shape (K, S)
        An optimal action :math:`\pi_t(s)` for every time and state (the lowest
        index among ties).

    Examples
    --------
    One state, two actions with costs 1 and 2, and terminal cost 5:

    >>> V, pi = backward_recursion([[[1.0], [1.0]]], [[1.0, 2.0]], 2, terminal=[5.0], minimize=True)
    >>> V[:, 0].tolist(), pi[:, 0].tolist()
    ([7.0, 6.0, 5.0], [0, 0])
    """
    if isinstance(P, FiniteMDP):
        if n_stages is not None:
            raise TypeError("backward_recursion(mdp, n_stages) takes no r: the reward is mdp.r")
        r, n_stages = None, r
    elif n_stages is None:
        raise TypeError("backward_recursion needs (mdp, n_stages) or (P, r, n_stages)")
    P, r, gamma = _problem(P, r, gamma, allow_one=True)
    K = check_integer(n_stages, "n_stages")
    n_s = P.shape[0]
    V = np.empty((K + 1, n_s))
    V[K] = 0.0 if terminal is None else as_float_array(terminal, "terminal", shape=(n_s,))
    policy = np.empty((K, n_s), dtype=np.intp)
    for t in range(K - 1, -1, -1):
        V[t], policy[t] = _greedy(r + gamma * P @ V[t + 1], minimize)
    return V, policy


@overload
def value_iteration(
    mdp: FiniteMDP, /, *, tol: float = 1e-10, max_iter: int = 100_000, minimize: bool = False
) -> tuple[np.ndarray, np.ndarray, int]: ...


@overload
def value_iteration(
    P, r, gamma: float, /, *, tol: float = 1e-10, max_iter: int = 100_000, minimize: bool = False
) -> tuple[np.ndarray, np.ndarray, int]: ...


def value_iteration(P, r=None, gamma=None, /, *, tol=1e-10, max_iter=100_000, minimize=False):
    r"""Discounted infinite-horizon values by iterating the Bellman operator.

    Called as ``value_iteration(mdp)`` on a :class:`~lib.mdp.FiniteMDP` with :math:`\gamma < 1`,
    or as ``value_iteration(P, r, gamma)`` on arrays.

    Parameters
    ----------
    mdp : FiniteMDP
        Gives ``P``, ``r`` and ``gamma``.
    P : array_like, shape (S, A, S)
    r : array_like, shape (S, A)
        Reward (or cost, with ``minimize=True``).
    gamma : float
        Discount in :math:`(0, 1)`.
    tol : float
        :math:`\epsilon`: the returned values are within ``tol`` of :math:`V^*` in
        the sup norm.
    max_iter : int
        Give up (``RuntimeError``) after this many sweeps.
    minimize : bool

    Returns
    -------
    V : numpy.ndarray, shape (S,)
    policy : numpy.ndarray of int, shape (S,)
        Greedy with respect to ``V``.
    n_iter : int
        Number of sweeps done.
    """
    if not isinstance(P, FiniteMDP) and gamma is None:
        raise TypeError("value_iteration needs (mdp) or (P, r, gamma)")
    P, r, gamma = _problem(P, r, gamma, allow_one=False)
    tol = check_positive(tol, "tol")
    max_iter = check_integer(max_iter, "max_iter", minimum=1)
    threshold = tol * (1 - gamma) / gamma
    V = np.zeros(P.shape[0])
    for n_iter in range(1, max_iter + 1):
        V_new, policy = _greedy(r + gamma * P @ V, minimize)
        if np.max(np.abs(V_new - V)) < threshold:
            return V_new, _greedy(r + gamma * P @ V_new, minimize)[1], n_iter
        V = V_new
    raise RuntimeError(f"value iteration did not reach tol={tol} in {max_iter} sweeps")


def lqr(A, B, Q, R, n_stages: int, Q_final=None) -> tuple[np.ndarray, np.ndarray]:
    r"""Finite-horizon discrete-time LQR by the Riccati recursion.

    Minimizes :math:`\sum_{t=0}^{K-1} (s_t^\top Q s_t + u_t^\top R u_t) + s_K^\top Q_K s_K`
    subject to :math:`s_{t+1} = A s_t + B u_t`. With :math:`S_K = Q_K`,

    .. math::

        L_t = (R + B^\top S_{t+1} B)^{-1} B^\top S_{t+1} A, \qquad
        S_t = Q + A^\top S_{t+1} (A - B L_t),

    the optimal input is :math:`u_t = -L_t s_t` and the optimal cost from
    :math:`s` at time :math:`t` is :math:`s^\top S_t s`.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    Q : array_like, shape (n, n)
        Symmetric positive semidefinite state cost.
    R : array_like, shape (m, m)
        Symmetric positive definite input cost.
    n_stages : int
        :math:`K \ge 1`.
    Q_final : array_like, shape (n, n), optional
        :math:`Q_K`; defaults to ``Q``.

    Returns
    -------
    gains : numpy.ndarray, shape (K, m, n)
        :math:`L_0, \dots, L_{K-1}`.
    S : numpy.ndarray, shape (K + 1, n, n)
        :math:`S_0, \dots, S_K`.
    """
    A, B, Q, R = as_linear_quadratic(A, B, Q, R)
    n, m = B.shape
    if np.any(np.linalg.eigvalsh((R + R.T) / 2) <= 0):
        raise ValueError("R must be positive definite")
    K = check_integer(n_stages, "n_stages", minimum=1)
    S = np.empty((K + 1, n, n))
    S[K] = Q if Q_final is None else as_float_array(Q_final, "Q_final", shape=(n, n))
    gains = np.empty((K, m, n))
    for t in range(K - 1, -1, -1):
        BS = B.T @ S[t + 1]
        gains[t] = np.linalg.solve(R + BS @ B, BS @ A)
        S[t] = Q + A.T @ S[t + 1] @ (A - B @ gains[t])
        S[t] = (S[t] + S[t].T) / 2
    return gains, S
