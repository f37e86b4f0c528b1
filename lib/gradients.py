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
:math:`\gamma^k` counted from time 0; dropping it estimates a different quantity.

The average is over trajectories (:math:`1/N`), not over time steps.
"""

from __future__ import annotations

import numpy as np

from ._checks import as_float_array, check_discount
from .mdp import FiniteMDP, Trajectories, discounted_values, discounted_visits, policy_values, state_distributions
from .policies import Policy, TabularPolicy

__all__ = [
    "discounted_return",
    "reward_to_go",
    "reinforce_gradient",
    "exact_policy_gradient",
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


def _baseline_values(baseline, traj: Trajectories, psi: np.ndarray, gamma: float) -> np.ndarray:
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
    if baseline is not None:
        psi = psi - _baseline_values(baseline, trajectories, psi, gamma)
    weights = psi / trajectories.n
    mask = trajectories.mask
    states = trajectories.states[:, :-1][mask]
    actions = trajectories.actions[mask]
    return policy.weighted_grad_log_prob(theta, states, actions, weights[mask])


def exact_policy_gradient(mdp: FiniteMDP, policy: TabularPolicy, theta, horizon: int | None) -> np.ndarray:
    r"""The exact :math:`\nabla_\theta J_H(\pi_\theta)` on a finite MDP, without sampling.

    Taking the expectation of the reward-to-go estimator step by step (conditioning the
    :math:`t`-th term on :math:`(s_t, a_t)`; the book derives it in Chapter 5, § The form the
    library computes) gives

    .. math::

        \nabla_\theta J_H = \sum_{t=0}^{H} \gamma^t \sum_{s} d_t(s) \sum_a
            Q_t(s, a)\, \nabla_\theta \pi_\theta(a \mid s),

    with the state marginals :math:`d_t` of :func:`lib.mdp.state_distributions` and
    the action values :math:`Q_t` of :func:`lib.mdp.policy_values`. The cost is
    :math:`O(H S^2 A)` plus one weighted score evaluation over the :math:`S A` pairs.
    With ``horizon=None`` it is the gradient of the infinite-horizon objective
    (for :math:`\gamma < 1`), :math:`\nabla_\theta J = \sum_s d^\gamma(s) \sum_a Q^\pi(s, a)
    \nabla_\theta \pi_\theta(a \mid s)`, from :func:`lib.mdp.discounted_visits` and
    :func:`lib.mdp.discounted_values`.

    Returns
    -------
    numpy.ndarray, shape ``policy.shape``
    """
    if horizon is None:
        M = discounted_visits(mdp, policy, theta)[:, None] * discounted_values(mdp, policy, theta)[1]
    else:
        d = state_distributions(mdp, policy, theta, horizon)
        _, Q = policy_values(mdp, policy, theta, horizon)
        discount = mdp.gamma ** np.arange(horizon + 1)
        M = np.einsum("t,ts,tsa->sa", discount, d, Q)
    return policy.weighted_grad_prob(theta, M)
