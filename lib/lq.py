r"""The exact cost of a linear feedback and the least-cost input sequence, both without the Riccati recursion.

For :math:`s_{t+1} = A s_t + B u_t + w_t` with :math:`w_t \sim \mathcal N(0, W)` independent,
and the feedback :math:`u_t = -L_t s_t`, the second moment
:math:`M_t = \mathbb E[s_t s_t^\top]` starts from :math:`M_0 = s_0 s_0^\top` and obeys

.. math::

    M_{t+1} = (A - B L_t)\, M_t\, (A - B L_t)^\top + W .

Because :math:`\mathbb E[s^\top Q s] = \operatorname{tr}(Q\, \mathbb E[s s^\top])`, the expected cost
:math:`\mathbb E\big[\sum_{t<K} (s_t^\top Q s_t + u_t^\top R u_t) + s_K^\top Q_K s_K\big]` is

.. math::

    \sum_{t=0}^{K-1} \operatorname{tr}\big((Q + L_t^\top R L_t) M_t\big) + \operatorname{tr}(Q_K M_K) .

No sampling: the cost is exact (:func:`linear_feedback_cost`). With :math:`W = 0` it is the cost
of the deterministic closed loop.

Without noise, the whole input sequence can also be optimized at once: the states are affine in
the inputs, so the cost is a quadratic function of them, minimized by one linear solve
(:func:`open_loop_optimum`). Both are independent of the Riccati recursion of :func:`lib.lqr`,
which is what makes them checks of it.
"""

from __future__ import annotations

import numpy as np

from ._checks import as_float_array, as_linear_quadratic, check_integer

__all__ = ["linear_feedback_cost", "open_loop_optimum"]


def linear_feedback_cost(A, B, Q, R, gains, s0, W=None, Q_final=None) -> float:
    r"""Expected cost of :math:`u_t = -L_t s_t` from :math:`s_0`, by second-moment propagation.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    Q : array_like, shape (n, n)
        State cost.
    R : array_like, shape (m, m)
        Input cost.
    gains : array_like, shape (K, m, n)
        :math:`L_0, \dots, L_{K-1}`, as returned by :func:`lib.lqr`.
    s0 : array_like, shape (n,)
        Initial state.
    W : array_like, shape (n, n), optional
        Noise covariance; zero by default.
    Q_final : array_like, shape (n, n), optional
        :math:`Q_K`; defaults to ``Q``.

    Returns
    -------
    float
    """
    A, B, Q, R = as_linear_quadratic(A, B, Q, R)
    n, m = B.shape
    gains = as_float_array(gains, "gains")
    if gains.ndim != 3 or gains.shape[1:] != (m, n):
        raise ValueError(f"gains must have shape (K, {m}, {n}), got shape {gains.shape}")
    s0 = as_float_array(s0, "s0", shape=(n,))
    W = np.zeros((n, n)) if W is None else as_float_array(W, "W", shape=(n, n))
    Q_final = Q if Q_final is None else as_float_array(Q_final, "Q_final", shape=(n, n))
    moment, total = np.outer(s0, s0), 0.0
    for L in gains:
        total += np.trace((Q + L.T @ R @ L) @ moment)
        closed = A - B @ L
        moment = closed @ moment @ closed.T + W
    return float(total + np.trace(Q_final @ moment))


def open_loop_optimum(A, B, Q, R, n_stages: int, s0, Q_final=None) -> tuple[np.ndarray, float]:
    r"""The input sequence of least cost from :math:`s_0`, by minimizing a quadratic in all inputs at once.

    For :math:`s_{t+1} = A s_t + B u_t` the state at time :math:`t` is affine in the stacked inputs
    :math:`U = (u_0, \dots, u_{K-1}) \in \mathbb R^{Km}`,

    .. math::

        s_t = A^t s_0 + \sum_{j<t} A^{t-1-j} B u_j = x_t + N_t U,

    with :math:`x_t = A^t s_0` and :math:`N_t \in \mathbb R^{n \times Km}` (:math:`N_0 = 0`,
    :math:`N_{t+1} = A N_t` plus :math:`B` in the columns of :math:`u_t`). With
    :math:`Q_t = Q` for :math:`t < K`, the cost
    :math:`J(U) = \sum_{t<K} (s_t^\top Q s_t + u_t^\top R u_t) + s_K^\top Q_K s_K` is therefore

    .. math::

        J(U) = U^\top H U + 2 g^\top U + \sum_{t=0}^{K} x_t^\top Q_t x_t,

    .. math::

        H = I_K \otimes R + \sum_{t=0}^{K} N_t^\top Q_t N_t, \qquad
        g = \sum_{t=0}^{K} N_t^\top Q_t x_t .

    If :math:`H` is positive definite (for instance :math:`R` positive definite and :math:`Q`,
    :math:`Q_K` positive semidefinite), the unique minimizer is :math:`U^* = -H^{-1} g`, the
    solution of :math:`\nabla J = 2 (H U + g) = 0`; its cost is computed by simulating it. Only
    the symmetric parts of :math:`Q`, :math:`R` and :math:`Q_K` enter the cost, so those are used.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    Q : array_like, shape (n, n)
        State cost.
    R : array_like, shape (m, m)
        Input cost.
    n_stages : int
        The horizon :math:`K \ge 1`.
    s0 : array_like, shape (n,)
        Initial state.
    Q_final : array_like, shape (n, n), optional
        :math:`Q_K`; defaults to ``Q``.

    Returns
    -------
    inputs : numpy.ndarray, shape (K, m)
        :math:`u^*_0, \dots, u^*_{K-1}`.
    cost : float
        :math:`J(U^*)`, the least cost from :math:`s_0`.

    Raises
    ------
    ValueError
        If :math:`H` is not positive definite, so that the cost has no unique minimum.
    """
    A, B, Q, R = as_linear_quadratic(A, B, Q, R)
    n, m = B.shape
    K = check_integer(n_stages, "n_stages", minimum=1)
    s0 = as_float_array(s0, "s0", shape=(n,))
    Q_final = Q if Q_final is None else as_float_array(Q_final, "Q_final", shape=(n, n))
    Q, R, Q_final = ((X + X.T) / 2 for X in (Q, R, Q_final))
    H, g = np.kron(np.eye(K), R), np.zeros(K * m)
    x, N = s0, np.zeros((n, K * m))
    for t in range(K + 1):
        Q_t = Q_final if t == K else Q
        H += N.T @ Q_t @ N
        g += N.T @ Q_t @ x
        if t < K:
            x, N = A @ x, A @ N
            N[:, t * m : (t + 1) * m] += B
    try:
        lower = np.linalg.cholesky(H)
    except np.linalg.LinAlgError:
        raise ValueError(
            "the cost has no unique minimum over the inputs: H is not positive definite "
            "(it is when R is positive definite and Q, Q_final are positive semidefinite)"
        ) from None
    inputs = -np.linalg.solve(lower.T, np.linalg.solve(lower, g)).reshape(K, m)
    return inputs, _rollout_cost(A, B, Q, R, Q_final, s0, inputs)


def _rollout_cost(A, B, Q, R, Q_final, s0, inputs) -> float:
    """:math:`J(U)` by simulating :math:`s_{t+1} = A s_t + B u_t` from ``s0``."""
    s, total = s0, 0.0
    for u in inputs:
        total += s @ Q @ s + u @ R @ u
        s = A @ s + B @ u
    return float(total + s @ Q_final @ s)
