r"""The noisy pendulum with a torque, discretized on a grid: a finite problem for dynamic programming.

The state :math:`s = (\theta, \dot\theta)` is restricted to the box
:math:`[-b_1, b_1] \times [-b_2, b_2]` with ``n`` equally spaced points per axis, so
:math:`|S| = n^2` (cell :math:`i n + j` is the point :math:`(\theta_i, \dot\theta_j)`). For every
grid state and torque :math:`u` the mean of the next state is the Euler step
:math:`f(s, u)` of :func:`lib.pendulum.step_distribution`, moved to the box's edge if it lies
outside; the kernel is the Gaussian density :math:`\mathcal N(f(s, u), \operatorname{diag}(\sigma_1^2,
\sigma_2^2))` evaluated at the grid points and normalized to sum to one (in logarithms,
shifted by their maximum, so that a small :math:`\sigma` cannot underflow every weight to zero),

.. math::

    P(s' \mid s, u) \propto \exp\Big(-\frac{(\theta' - f_1)^2}{2\sigma_1^2}
        - \frac{(\dot\theta' - f_2)^2}{2\sigma_2^2}\Big),

and the stage cost is :math:`c(s, u) = q_1 \theta^2 + q_2 \dot\theta^2 + \rho u^2`. The table has
:math:`|S|^2 |A|` entries: it grows like :math:`n^4` on a two-dimensional grid.
"""

from __future__ import annotations

import numpy as np

from ._checks import as_float_array, check_integer, check_positive
from .pendulum import GRAVITY, step_distribution

__all__ = ["pendulum_grid_problem"]


def pendulum_grid_problem(
    n: int,
    box,
    torques,
    sigma,
    delta: float,
    weights=(1.0, 0.1, 0.01),
    m: float = 1.0,
    g: float = GRAVITY,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Grid, kernel and cost of the pendulum discretized with ``n`` points per axis.

    Parameters
    ----------
    n : int
        Points per axis, >= 2.
    box : array_like, shape (2,)
        Half-widths :math:`(b_1, b_2) > 0` of the box (rad, rad/s).
    torques : array_like, shape (A,)
        The action set.
    sigma : array_like, shape (2,)
        Noise standard deviations :math:`(\sigma_1, \sigma_2) > 0`.
    delta : float
        Euler step.
    weights : tuple of three floats
        :math:`(q_1, q_2, \rho)` of the stage cost.
    m, g : float
        As in :mod:`lib.pendulum`.

    Returns
    -------
    grid : numpy.ndarray, shape (n^2, 2)
    P : numpy.ndarray, shape (n^2, A, n^2)
    cost : numpy.ndarray, shape (n^2, A)
    """
    n = check_integer(n, "n", minimum=2)
    box = as_float_array(box, "box", shape=(2,))
    if np.any(box <= 0):
        raise ValueError(f"box must hold two half-widths > 0, got {box.tolist()}")
    torques = as_float_array(torques, "torques")
    if torques.ndim != 1 or torques.size == 0:
        raise ValueError(f"torques must be a non-empty vector, got shape {torques.shape}")
    sigma = as_float_array(sigma, "sigma", shape=(2,))
    if np.any(sigma <= 0):
        raise ValueError(f"sigma must hold two standard deviations > 0, got {sigma.tolist()}")
    delta = check_positive(delta, "delta")
    q1, q2, rho = (float(w) for w in as_float_array(weights, "weights", shape=(3,)))
    axes = [np.linspace(-b, b, n) for b in box]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 2)
    states = np.broadcast_to(grid[:, None, :], (len(grid), len(torques), 2))
    mean, _ = step_distribution(states, delta, sigma, m=m, g=g, u=torques[None, :])
    mean = np.clip(mean, -box, box)
    log_w1 = -0.5 * ((axes[0] - mean[..., 0, None]) / sigma[0]) ** 2
    log_w2 = -0.5 * ((axes[1] - mean[..., 1, None]) / sigma[1]) ** 2
    log_w = (log_w1[..., :, None] + log_w2[..., None, :]).reshape(len(grid), len(torques), -1)
    w = np.exp(log_w - log_w.max(axis=2, keepdims=True))
    P = w / w.sum(axis=2, keepdims=True)
    cost = q1 * grid[:, :1] ** 2 + q2 * grid[:, 1:] ** 2 + rho * torques[None, :] ** 2
    return grid, P, cost
