r"""Policy gradients: the exact :math:`\nabla_\theta J_H` and its REINFORCE estimates.

The policy gradient theorem of the lecture reads

.. math::

    \nabla_\theta J_H(\pi_\theta)
    = \mathbb E_{\tau_H \sim p_\theta}\Big[\Big(\sum_{t=0}^{H} \gamma^t r(s_t, a_t)\Big)
      \Big(\sum_{t=0}^{H} \nabla_\theta \log \pi_\theta(a_t \mid s_t)\Big)\Big],

and REINFORCE replaces the expectation by the mean over :math:`N` sampled
trajectories. Every estimator here has the form

.. math::

    \hat g = \frac1N \sum_{i=1}^{N} \sum_{t=0}^{H} \big(\Psi^i_t - \gamma^t b_t(s^i_t)\big)\,
             \nabla_\theta \log \pi_\theta(a^i_t \mid s^i_t),

with :math:`\Psi^i_t = R(\tau^i)` (the lecture's total return) or the reward-to-go
:math:`\Psi^i_t = G^i_t = \sum_{k=t}^{H} \gamma^k r(s^i_k, a^i_k)`, and a baseline
:math:`b_t(s)` that does not depend on :math:`a_t`. All are unbiased: the reward-to-go
drops the terms :math:`\gamma^k r_k \nabla \log \pi(a_t \mid s_t)` with :math:`k < t`,
whose expectation is zero because :math:`\mathbb E[\nabla \log \pi(a_t \mid s_t) \mid s_t] = 0`;
the same identity removes the baseline. Note that :math:`G_t` keeps the factor
:math:`\gamma^k` counted from time 0. Restarting the discount at each step,
:math:`\sum_{k \ge t} \gamma^{k-t} r_k`, gives an estimator that is biased for
:math:`\nabla_\theta J_H` and in general is not the gradient of any function (Nota and
Thomas, 2020).

Among the constant baselines :math:`b` of the lecture's estimator
:math:`X(b) = (R(\tau) - b) \sum_t \nabla_\theta \log \pi_\theta(a_t \mid s_t)`, the one that
minimizes the total variance :math:`\operatorname{tr} \operatorname{Cov}[X(b)]` is
:math:`b^* = \mathbb E[\lVert\psi\rVert^2 R] / \mathbb E[\lVert\psi\rVert^2]` with
:math:`\psi = \sum_t \nabla_\theta \log \pi_\theta(a_t \mid s_t)` (Greensmith, Bartlett and
Baxter, 2004): :func:`optimal_constant_baseline`.

The average is over trajectories (:math:`1/N`), not over time steps.
"""

from __future__ import annotations

import numpy as np

from ._checks import as_float_array, check_discount, check_integer
from .mdp import (
    FiniteMDP,
    Trajectories,
    _discounted,
    _discounted_values,
    _discounted_visits,
    _policy_kernel,
    _policy_values,
    _state_distributions,
)
from .policies import Policy, TabularPolicy

__all__ = [
    "discounted_return",
    "reward_to_go",
    "reinforce_gradient",
    "exact_policy_gradient",
    "trajectory_scores",
    "optimal_constant_baseline",
]


def _rewards(rewards) -> np.ndarray:
    rewards = as_float_array(rewards, "rewards")
    if rewards.ndim != 2:
        raise ValueError(f"rewards must have shape (n, H + 1), got shape {rewards.shape}")
    return rewards


def discounted_return(rewards, gamma: float) -> np.ndarray:
    r"""The returns :math:`R(\tau^i) = \sum_{t=0}^{H} \gamma^t r^i_t`.

    Parameters
    ----------
    rewards : array_like, shape (n, H + 1)
        :math:`r^i_t = r(s^i_t, a^i_t)`, accumulated in float64.
    gamma : float
        Discount in :math:`(0, 1]`.

    Returns
    -------
    numpy.ndarray, shape (n,)
    """
    rewards = _rewards(rewards)
    return rewards @ check_discount(gamma) ** np.arange(rewards.shape[1])


def reward_to_go(rewards, gamma: float) -> np.ndarray:
    r"""The discounted rewards-to-go :math:`G^i_t = \sum_{k=t}^{H} \gamma^k r^i_k`.

    The factor :math:`\gamma^k` is counted from time 0, so :math:`G^i_0 = R(\tau^i)`.
    Computed by the recursion :math:`G_H = \gamma^H r_H`,
    :math:`G_t = \gamma^t r_t + G_{t+1}` (a reversed cumulative sum).

    Parameters
    ----------
    rewards : array_like, shape (n, H + 1)
    gamma : float

    Returns
    -------
    numpy.ndarray, shape (n, H + 1)
    """
    rewards = _rewards(rewards)
    discounted = rewards * check_discount(gamma) ** np.arange(rewards.shape[1])
    return np.cumsum(discounted[:, ::-1], axis=1)[:, ::-1]


_reward_to_go = reward_to_go


def _baseline_values(
    baseline, traj: Trajectories, psi: np.ndarray, gamma: float, discount_baseline: bool = True
) -> np.ndarray:
    """The term subtracted from :math:`\\Psi`, shape (n, H + 1)."""
    n, steps = psi.shape
    if baseline is None:
        return np.zeros_like(psi)
    if isinstance(baseline, str):
        if baseline != "mean":
            raise ValueError(f'baseline must be None, a number, an array or "mean", got {baseline!r}')
        if n < 2:
            raise ValueError('baseline="mean" needs at least 2 trajectories (it leaves each one out)')
        return (psi.sum(axis=0, keepdims=True) - psi) / (n - 1)
    discount = gamma ** np.arange(steps)
    b = as_float_array(baseline, "baseline")
    if not discount_baseline:
        if b.ndim != 0:
            raise ValueError(f"discount_baseline=False needs a number as baseline, got an array of shape {b.shape}")
        return np.broadcast_to(b, psi.shape)
    if b.ndim == 0:
        return np.broadcast_to(b * discount, psi.shape)
    if traj.states.ndim != 2:
        raise ValueError("a state-dependent baseline needs finite (integer) states")
    s = traj.states[:, :-1].astype(np.intp)
    if b.ndim in (1, 2) and s.size and s.max() >= b.shape[-1]:
        raise ValueError(
            f"baseline of shape {b.shape} must have one entry per state; the trajectories visit state {s.max()}"
        )
    if b.ndim == 1:
        return b[s] * discount
    if b.ndim == 2 and b.shape[0] == steps:
        return b[np.arange(steps)[None, :], s] * discount
    raise ValueError(f"baseline must have shape (S,) or (H + 1, S) = ({steps}, S), got {b.shape}")


def reinforce_gradient(
    trajectories: Trajectories,
    policy: Policy,
    theta,
    gamma: float,
    *,
    reward_to_go: bool = False,
    baseline=None,
    discount_baseline: bool = True,
) -> np.ndarray:
    r"""The Monte Carlo policy gradient :math:`\hat g` from :math:`N` trajectories.

    With the defaults this is the lecture's estimator

    .. math::

        \hat g = \frac1N \sum_{i=1}^{N} \Big(\sum_{t=0}^{H} \gamma^t r^i_t\Big)
                 \Big(\sum_{t=0}^{H} \nabla_\theta \log \pi_\theta(a^i_t \mid s^i_t)\Big).

    Parameters
    ----------
    trajectories : Trajectories
        :math:`N` trajectories of horizon :math:`H` (steps outside ``mask`` are ignored).
    policy : Policy
        A policy of :mod:`lib.policies`, or any object with the methods :class:`~lib.policies.Policy` lists.
    theta : numpy.ndarray, shape ``policy.shape``
    gamma : float
        The discount in :math:`(0, 1]` used for the returns.
    reward_to_go : bool
        Weight step :math:`t` by :math:`G_t = \sum_{k \ge t} \gamma^k r_k` instead of
        the whole return.
    baseline : None, float, array of shape (S,) or (H + 1, S), or ``"mean"``
        Subtract :math:`\gamma^t b_t(s_t)` from the weight of step :math:`t`; a number
        is a constant :math:`b`. ``"mean"`` subtracts, for trajectory :math:`i`, the mean
        of the other trajectories' weights at the same :math:`t` (leave-one-out, so
        the estimate stays unbiased).
    discount_baseline : bool
        With ``False`` a number ``baseline`` is subtracted as :math:`b` from every step's weight,
        not as :math:`\gamma^t b`; with the total return this is
        :math:`\frac1N \sum_i (R(\tau^i) - b) \sum_t \nabla_\theta \log \pi_\theta(a^i_t \mid s^i_t)`,
        the estimator that :func:`optimal_constant_baseline` is for.

    Returns
    -------
    numpy.ndarray, shape ``policy.shape``
    """
    if not isinstance(trajectories, Trajectories):
        raise TypeError(f"trajectories must be a lib.mdp.Trajectories, got {type(trajectories).__name__}")
    gamma = check_discount(gamma)
    rewards = trajectories.rewards
    if reward_to_go:
        psi = _reward_to_go(rewards, gamma)
    else:
        psi = np.broadcast_to(discounted_return(rewards, gamma)[:, None], rewards.shape)
    if not isinstance(discount_baseline, bool):
        raise TypeError(f"discount_baseline must be a bool, got {discount_baseline!r}")
    if baseline is not None:
        psi = psi - _baseline_values(baseline, trajectories, psi, gamma, discount_baseline)
    weights = psi / trajectories.n
    mask = trajectories.mask
    states = trajectories.states[:, :-1][mask]
    actions = trajectories.actions[mask]
    return policy.weighted_grad_log_prob(theta, states, actions, weights[mask])


def exact_policy_gradient(mdp: FiniteMDP, policy: TabularPolicy, theta, horizon: int | None) -> np.ndarray:
    r"""The exact :math:`\nabla_\theta J_H(\pi_\theta)` on a finite MDP, without sampling.

    Taking the expectation of the reward-to-go estimator step by step (conditioning the
    :math:`t`-th term on :math:`(s_t, a_t)`; the book proves it in Chapter 5, § The policy
    gradient theorem with action values) gives

    .. math::

        \nabla_\theta J_H = \sum_{t=0}^{H} \gamma^t \sum_{s} d_t(s) \sum_a
            Q_t(s, a)\, \nabla_\theta \pi_\theta(a \mid s),

    with the state marginals :math:`d_t` of :func:`lib.mdp.state_distributions` and
    the action values :math:`Q_t` of :func:`lib.mdp.policy_values`. The cost is
    :math:`O(H S^2 A)` plus one weighted score evaluation over the :math:`S A` pairs.
    With ``horizon=None`` it is the gradient of the infinite-horizon objective
    (for :math:`\gamma < 1`), :math:`\nabla_\theta J = \sum_s d^\gamma(s) \sum_a Q^\pi(s, a)
    \nabla_\theta \pi_\theta(a \mid s)` with the unnormalized discounted visits
    :math:`d^\gamma = \sum_t \gamma^t d_t` (the limit :math:`H \to \infty`, Chapter 5,
    § The infinite horizon), from :func:`lib.mdp.discounted_visits` and
    :func:`lib.mdp.discounted_values`.

    Returns
    -------
    numpy.ndarray, shape ``policy.shape``
    """
    pi, P_pi = _policy_kernel(mdp, policy, theta)
    if horizon is None:
        _discounted(mdp)
        M = _discounted_visits(mdp, P_pi)[:, None] * _discounted_values(mdp, pi, P_pi)[1]
    else:
        horizon = check_integer(horizon, "horizon", minimum=0)
        d = _state_distributions(mdp, P_pi, horizon)
        _, Q = _policy_values(mdp, pi, horizon)
        discount = mdp.gamma ** np.arange(horizon + 1)
        M = np.einsum("t,ts,tsa->sa", discount, d, Q)
    return policy.weighted_grad_prob(theta, M)


def trajectory_scores(trajectories: Trajectories, policy: Policy, theta) -> np.ndarray:
    r"""The score of each trajectory, :math:`\psi^i = \sum_t \nabla_\theta \log \pi_\theta(a^i_t \mid s^i_t)`.

    By Fact 1 this is :math:`\nabla_\theta \log p_\theta(\tau^i)`. The sum runs over the steps in
    ``mask`` (a trajectory stopped at an absorbing state has no scores after the stop).

    Parameters
    ----------
    trajectories : Trajectories
        :math:`N` trajectories of horizon :math:`H`.
    policy : Policy
    theta : numpy.ndarray, shape ``policy.shape``

    Returns
    -------
    numpy.ndarray, shape ``(N,) + policy.shape``
    """
    if not isinstance(trajectories, Trajectories):
        raise TypeError(f"trajectories must be a lib.mdp.Trajectories, got {type(trajectories).__name__}")
    n, steps = trajectories.mask.shape
    out = np.zeros((n,) + tuple(policy.shape))
    rows, cols = np.nonzero(trajectories.mask)
    if rows.size:
        states = trajectories.states[rows, cols]
        scores = policy.grad_log_prob(theta, states, trajectories.actions[rows, cols])
        np.add.at(out, rows, scores)
    return out


def optimal_constant_baseline(returns, scores, probabilities=None) -> float:
    r"""The constant baseline of least variance for the lecture's estimator (Greensmith et al. 2004).

    For the lecture's estimator with a constant baseline, :math:`X(b) = (R - b)\, \psi` with
    :math:`\psi = \nabla_\theta \log p_\theta(\tau)`, the mean :math:`\mathbb E[X(b)]` does not
    depend on :math:`b` (:math:`\mathbb E[\psi] = 0` for a parameterization whose scores have mean
    zero, such as the softmax), and the total variance

    .. math::

        \operatorname{tr} \operatorname{Cov}[X(b)] = \mathbb E\lVert (R - b) \psi \rVert^2
            - \lVert \mathbb E[X] \rVert^2
        = \mathbb E[\lVert\psi\rVert^2 R^2] - 2 b\, \mathbb E[\lVert\psi\rVert^2 R]
            + b^2\, \mathbb E[\lVert\psi\rVert^2] - \lVert \mathbb E[X] \rVert^2

    is a quadratic in :math:`b`, least at
    :math:`b^* = \mathbb E[\lVert\psi\rVert^2 R] / \mathbb E[\lVert\psi\rVert^2]`. For
    one decision between two actions with :math:`\pi_\theta(a_1) = \theta` it is
    :math:`(1 - \theta) R(a_1) + \theta R(a_2)`.

    Parameters
    ----------
    returns : array_like, shape (n,)
        :math:`R(\tau^j)`.
    scores : array_like, shape (n, ...)
        :math:`\psi^j`, for instance from :func:`trajectory_scores`.
    probabilities : array_like, shape (n,), optional
        :math:`p_\theta(\tau^j)` when the :math:`n` trajectories are all of them (the exact
        :math:`b^*`); ``None`` weights each equally (the sample estimate).

    Returns
    -------
    float
    """
    returns = as_float_array(returns, "returns")
    if returns.ndim != 1:
        raise ValueError(f"returns must have shape (n,), got shape {returns.shape}")
    scores = as_float_array(scores, "scores")
    if scores.ndim < 1 or scores.shape[0] != returns.size:
        raise ValueError(f"scores must have shape (n, ...) with n = {returns.size}, got shape {scores.shape}")
    if probabilities is None:
        weights = np.full(returns.size, 1.0 / max(returns.size, 1))
    else:
        weights = as_float_array(probabilities, "probabilities", shape=returns.shape)
        if np.any(weights < 0):
            raise ValueError("probabilities must be >= 0")
    squared = np.sum(scores.reshape(returns.size, -1) ** 2, axis=1)
    denominator = float(weights @ squared)
    if denominator <= 0:
        raise ValueError("every score is zero, so every constant baseline has the same variance")
    return float(weights @ (squared * returns)) / denominator
