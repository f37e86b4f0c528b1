r"""The exact expected cost of a linear feedback on a linear system with additive Gaussian noise.

For :math:`s_{t+1} = A s_t + B u_t + w_t`, :math:`w_t \sim \mathcal N(0, W)` independent,
and the feedback :math:`u_t = -L_t s_t`, the second moment
:math:`M_t = \mathbb E[s_t s_t^\top]` starts from :math:`M_0 = s_0 s_0^\top` and obeys

.. math::

    M_{t+1} = (A - B L_t)\, M_t\, (A - B L_t)^\top + W .

Because :math:`\mathbb E[s^\top Q s] = \operatorname{tr}(Q\, \mathbb E[s s^\top])`, the expected cost
:math:`\mathbb E\big[\sum_{t<K} (s_t^\top Q s_t + u_t^\top R u_t) + s_K^\top Q_K s_K\big]` is

.. math::

    \sum_{t=0}^{K-1} \operatorname{tr}\big((Q + L_t^\top R L_t) M_t\big) + \operatorname{tr}(Q_K M_K) .

No sampling: the cost is exact. With :math:`W = 0` it is the cost of the deterministic closed loop.
"""

from __future__ import annotations

import numpy as np

from ._checks import as_float_array, as_linear_quadratic

__all__ = ["linear_feedback_cost"]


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
