r"""Finite Markov decision processes: the tuple, sampling, trajectory probabilities and exact returns.

A finite MDP is the lecture's tuple :math:`(S, A, P, \rho)` with a reward
:math:`r : S \times A \to \mathbb R` and a discount :math:`\gamma \in (0, 1]`:

* :math:`P(s' \mid s, a) \ge 0` with :math:`\sum_{s'} P(s' \mid s, a) = 1` for every
  :math:`(s, a)`, stored as ``P[s, a, s']``;
* :math:`\rho(s) \ge 0` with :math:`\sum_s \rho(s) = 1`, stored as ``rho[s]``;
* :math:`r(s, a)`, the reward for taking action :math:`a` in state :math:`s`, stored
  as ``r[s, a]``.

Time indexing follows the lecture. A trajectory of horizon :math:`H` is
:math:`\tau_H = (s_0, a_0, s_1, a_1, \dots, s_H, a_H, s_{H+1})`: it holds
:math:`H + 1` actions and :math:`H + 2` states. Its return is
:math:`R(\tau_H) = \sum_{t=0}^{H} \gamma^t r(s_t, a_t)` and the objective is
:math:`J_H(\pi_\theta) = \mathbb E_{\tau_H \sim p_\theta}[R(\tau_H)]`, where (Fact 1)

.. math::

    p_\theta(\tau_H) = \rho(s_0) \prod_{t=0}^{H} \pi_\theta(a_t \mid s_t)\, P(s_{t+1} \mid s_t, a_t).

A state :math:`s` is *absorbing* when :math:`P(s \mid s, a) = 1` and :math:`r(s, a) = 0`
for every action. Once a trajectory reaches such a state nothing it does changes its
return, so :func:`sample_trajectories` stops sampling it there and marks the remaining
steps in :attr:`Trajectories.mask`; the REINFORCE estimators stay unbiased, because
the score :math:`\nabla_\theta \log \pi_\theta(a_t \mid s_t)` of every dropped step
has conditional mean zero and multiplies a reward that no longer changes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import _sampling
from ._checks import (
    PROBABILITY_TOLERANCE,
    as_float_array,
    as_kernel,
    check_discount,
    check_distribution,
    check_generator,
    check_indices,
    check_integer,
)
from .policies import TabularPolicy

__all__ = [
    "FiniteMDP",
    "Trajectories",
    "sample_trajectories",
    "trajectory_probability",
    "expected_return",
    "state_distributions",
    "policy_values",
    "discounted_values",
    "discounted_visits",
    "index_dtype",
]

def index_dtype(n: int) -> np.dtype:
    """The smallest unsigned integer type that holds the indices ``0 … n - 1``."""
    return np.min_scalar_type(max(n - 1, 0))


@dataclass(frozen=True, eq=False)
class FiniteMDP:
    r"""A finite MDP :math:`(S, A, P, \rho)` with reward :math:`r` and discount :math:`\gamma`.

    Parameters
    ----------
    P : array_like, shape (S, A, S)
        Transition kernel, ``P[s, a, s'] =`` :math:`P(s' \mid s, a)`; every row
        ``P[s, a]`` is a probability vector (to within 1e-8).
    r : array_like, shape (S, A)
        Expected reward :math:`r(s, a)`.
    rho : array_like, shape (S,)
        Initial state distribution :math:`\rho`.
    gamma : float
        Discount factor in :math:`(0, 1]`.

    Raises
    ------
    ValueError
        If a shape disagrees, a probability is negative, a row does not sum to 1, a
        value is not finite, or ``gamma`` lies outside :math:`(0, 1]`.

    Examples
    --------
    A two-state chain where action 1 moves to the other state:

    >>> import numpy as np
    >>> P = np.array([[[1, 0], [0, 1]], [[0, 1], [1, 0]]], dtype=float)
    >>> mdp = FiniteMDP(P, r=[[0, 1], [0, 0]], rho=[1, 0], gamma=0.9)
    >>> mdp.n_states, mdp.n_actions
    (2, 2)
    """

    P: np.ndarray
    r: np.ndarray
    rho: np.ndarray
    gamma: float
    absorbing: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        P = as_kernel(self.P)
        n_s, n_a = P.shape[:2]
        r = as_float_array(self.r, "r", shape=(n_s, n_a))
        rho = as_float_array(self.rho, "rho", shape=(n_s,))
        check_distribution(rho, "rho")
        gamma = check_discount(self.gamma)
        stay = P[np.arange(n_s), :, np.arange(n_s)]
        absorbing = np.all(stay >= 1 - PROBABILITY_TOLERANCE, axis=1) & np.all(r == 0, axis=1)
        for name, value in (("P", P), ("r", r), ("rho", rho), ("absorbing", absorbing)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "gamma", gamma)

    @property
    def n_states(self) -> int:
        """Number of states :math:`|S|`."""
        return self.P.shape[0]

    @property
    def n_actions(self) -> int:
        """Number of actions :math:`|A|`."""
        return self.P.shape[1]

    @classmethod
    def from_gymnasium(cls, env, gamma: float) -> FiniteMDP:
        r"""Build a :class:`FiniteMDP` from a Gymnasium toy-text environment.

        Reads the transition table ``env.unwrapped.P[s][a]``, a list of
        ``(prob, next_state, reward, terminated)``. Entries with the same next state
        are summed (FrozenLake lists a wall bump twice). The reward becomes its
        expectation :math:`r(s, a) = \sum_{s'} P(s' \mid s, a)\, R(s, a, s')`, which
        leaves every expected return unchanged. A transition with
        ``terminated=True`` leads to its state, which is made absorbing with zero
        reward, as Gymnasium ends the episode there. The initial distribution is
        ``env.unwrapped.initial_state_distrib`` when present, else uniform.

        Parameters
        ----------
        env : gymnasium.Env
            An environment whose ``unwrapped`` has the table ``P`` and discrete
            observation and action spaces.
        gamma : float
            Discount factor in :math:`(0, 1]`.
        """
        base = getattr(env, "unwrapped", env)
        table = getattr(base, "P", None)
        if not isinstance(table, dict):
            raise TypeError("env must be a toy-text environment with a transition table env.unwrapped.P")
        n_s = int(base.observation_space.n)
        n_a = int(base.action_space.n)
        P = np.zeros((n_s, n_a, n_s))
        r = np.zeros((n_s, n_a))
        terminal = np.zeros(n_s, dtype=bool)
        for s in range(n_s):
            for a in range(n_a):
                for prob, s_next, reward, terminated in table[s][a]:
                    P[s, a, s_next] += prob
                    r[s, a] += prob * float(reward)
                    terminal[s_next] |= bool(terminated)
        P[terminal] = 0.0
        P[terminal, :, terminal] = 1.0
        r[terminal] = 0.0
        rho = np.asarray(getattr(base, "initial_state_distrib", np.full(n_s, 1.0 / n_s)), float)
        return cls(P, r, rho / rho.sum(), gamma)


class Trajectories:
    r"""A batch of :math:`n` trajectories :math:`\tau_H` of one horizon :math:`H`.

    A trajectory holds :math:`H + 1` steps :math:`(s_t, a_t, r_t)` and the state :math:`s_{H+1}`
    after the last one. The batch holds its states in one of two forms:

    * *indices* (:attr:`indexed` is ``True``), as a finite MDP numbers them: ``states`` of shape
      ``(n, H + 2)`` and ``actions`` of shape ``(n, H + 1)``, both of an integer type;
    * *vectors*, as a simulator observes them: ``states`` of shape ``(n, H + 2, k)`` and
      ``actions`` of shape ``(n, H + 1, m)``, both float.

    The constructor checks these shapes once; to build a batch from the visited states
    :math:`s_0, \dots, s_H` alone, without :math:`s_{H+1}`, use :meth:`from_steps`.

    Parameters
    ----------
    states : array_like, shape (n, H + 2) of int, or (n, H + 2, k) of float
        :math:`s_0, \dots, s_{H+1}`.
    actions : array_like, shape (n, H + 1) of int, or (n, H + 1, m) of float
        :math:`a_0, \dots, a_H`.
    rewards : array_like, shape (n, H + 1)
        :math:`r_t = r(s_t, a_t)`, stored as float64.
    mask : array_like of bool, shape (n, H + 1), optional
        ``True`` where step :math:`t` was taken; ``False`` after an episode ended (there the
        state stays, the action is 0 and the reward 0). All ``True`` by default.

    Raises
    ------
    ValueError
        If a shape disagrees with the others, the states and actions are not both indices or
        both vectors, an index is negative, or a reward is not finite.

    Examples
    --------
    >>> traj = Trajectories([[0, 1, 1]], [[1, 0]], [[0.0, 1.0]])
    >>> traj.n, traj.horizon, traj.indexed
    (1, 1, True)
    """

    def __init__(self, states, actions, rewards, mask=None):
        states, actions = np.asarray(states), np.asarray(actions)
        indexed = states.ndim == 2
        if indexed:
            states = check_indices(states, "states", None, 2)
            actions = check_indices(actions, "actions", None, 2)
        elif states.ndim == 3 and actions.ndim == 3:
            states = as_float_array(states, "states")
            actions = as_float_array(actions, "actions")
        else:
            raise ValueError(
                "states and actions must be indices of shapes (n, H + 2) and (n, H + 1), or vectors of "
                f"shapes (n, H + 2, k) and (n, H + 1, m); got shapes {states.shape} and {actions.shape}"
            )
        n, steps = actions.shape[:2]
        if states.shape[:2] != (n, steps + 1):
            raise ValueError(
                f"states must hold H + 2 = {steps + 1} states per trajectory to match actions of shape "
                f"{actions.shape}, got shape {states.shape}; Trajectories.from_steps adds s_(H+1)"
            )
        rewards = as_float_array(rewards, "rewards", shape=(n, steps))
        if mask is None:
            mask = np.ones((n, steps), dtype=bool)
        mask = np.asarray(mask)
        if mask.dtype != bool or mask.shape != (n, steps):
            raise ValueError(f"mask must be a bool array of shape {(n, steps)}, got {mask.dtype} {mask.shape}")
        self._states, self._actions = states, actions
        self._rewards, self._mask = rewards, mask
        self._lengths = self._reward_table = None

    @classmethod
    def from_steps(cls, states, actions, rewards, mask=None) -> Trajectories:
        r"""A batch from the states :math:`s_0, \dots, s_H` of the steps, without :math:`s_{H+1}`.

        The state after the last step is taken to be :math:`s_{H+1} = s_H`. Nothing in
        :mod:`lib.gradients` reads :math:`s_{H+1}`, so the estimators are the same whatever it is.

        Parameters
        ----------
        states : array_like, shape (n, H + 1) of int, or (n, H + 1, k) of float
            :math:`s_0, \dots, s_H`.
        actions, rewards, mask
            As in :class:`Trajectories`.

        Examples
        --------
        >>> Trajectories.from_steps([[0, 1]], [[1, 0]], [[0.0, 1.0]]).states
        array([[0, 1, 1]])
        """
        states = np.asarray(states)
        if states.ndim not in (2, 3) or states.shape[1] == 0:
            raise ValueError(f"states must have shape (n, H + 1) or (n, H + 1, k), got shape {states.shape}")
        return cls(np.concatenate([states, states[:, -1:]], axis=1), actions, rewards, mask)

    @classmethod
    def _sampled(cls, states: np.ndarray, actions: np.ndarray, lengths: np.ndarray, reward_table: np.ndarray):
        """What :func:`sample_trajectories` returns: rewards and mask computed when first read.

        A large batch then holds only its small integer arrays until an estimator needs the
        rewards. The arrays come from the sampler, so they are not checked again.
        """
        traj = cls.__new__(cls)
        traj._states, traj._actions = states, actions
        traj._rewards = traj._mask = None
        traj._lengths, traj._reward_table = lengths, reward_table
        return traj

    @property
    def states(self) -> np.ndarray:
        r""":math:`s_0, \dots, s_{H+1}`: shape ``(n, H + 2)`` (indices) or ``(n, H + 2, k)`` (vectors)."""
        return self._states

    @property
    def actions(self) -> np.ndarray:
        r""":math:`a_0, \dots, a_H`: shape ``(n, H + 1)`` (indices) or ``(n, H + 1, m)`` (vectors)."""
        return self._actions

    @property
    def indexed(self) -> bool:
        """Whether the states and actions are indices (``True``) or vectors (``False``)."""
        return self._states.ndim == 2

    @property
    def n(self) -> int:
        """Number of trajectories :math:`n`."""
        return self._actions.shape[0]

    @property
    def horizon(self) -> int:
        """The horizon :math:`H` (the last action's time index)."""
        return self._actions.shape[1] - 1

    @property
    def mask(self) -> np.ndarray:
        r"""``True`` where step :math:`t` was taken, shape ``(n, H + 1)``, bool.

        From :func:`sample_trajectories`, ``False`` after the trajectory entered an absorbing
        zero-reward state; from :func:`~lib.training.rollout`, after the episode ended.
        """
        if self._mask is None:
            self._mask = np.arange(self.horizon + 1)[None, :] < self._lengths[:, None]
        return self._mask

    @property
    def rewards(self) -> np.ndarray:
        r"""The rewards :math:`r_t = r(s_t, a_t)`, shape ``(n, H + 1)``, float64; 0 where :attr:`mask` is ``False``."""
        if self._rewards is None:
            r = self._reward_table[self._states[:, :-1], self._actions]
            r[~self.mask] = 0.0
            self._rewards = r
        return self._rewards


def _check_horizon(horizon) -> int:
    return check_integer(horizon, "horizon", minimum=0)


def sample_trajectories(
    mdp: FiniteMDP, policy: TabularPolicy, theta, horizon: int, n: int, rng: np.random.Generator
) -> Trajectories:
    r"""Sample :math:`n` trajectories :math:`\tau_H \sim p_\theta` at once.

    :math:`s_0 \sim \rho`, then for :math:`t = 0, \dots, H`:
    :math:`a_t \sim \pi_\theta(\cdot \mid s_t)` and :math:`s_{t+1} \sim P(\cdot \mid s_t, a_t)`,
    drawn together as one pair from :math:`\pi_\theta(a \mid s_t)\, P(s' \mid s_t, a)` with one
    uniform number per trajectory and step. The loop runs over time only; at each step
    every live trajectory is advanced together. Trajectories that have entered an
    absorbing zero-reward state are not advanced any further (see :class:`Trajectories`).

    Parameters
    ----------
    mdp : FiniteMDP
    policy : TabularPolicy
        A discrete policy of :mod:`lib.policies`; only its table ``probs(theta)`` is read.
    theta : numpy.ndarray, shape ``policy.shape``
    horizon : int
        :math:`H \ge 0`.
    n : int
        Number of trajectories, >= 1.
    rng : numpy.random.Generator

    Returns
    -------
    Trajectories
    """
    horizon = _check_horizon(horizon)
    n = check_integer(n, "n", minimum=1)
    rng = check_generator(rng)
    table = _sampling.step_table(mdp.P, _policy_table(mdp, policy, theta))
    # Time-major buffers: every step writes contiguous rows. The results are their transposes (views).
    states = np.empty((horizon + 2, n), dtype=index_dtype(mdp.n_states))
    actions = np.zeros((horizon + 1, n), dtype=index_dtype(mdp.n_actions))
    lengths = np.full(n, horizon + 1, dtype=np.intp)
    s = np.searchsorted(_sampling.scaled_cdf(mdp.rho), rng.random(n), side="right")
    states[0] = s
    live = np.flatnonzero(~mdp.absorbing[s])
    lengths[mdp.absorbing[s]] = 0
    s = s[live]
    for t in range(horizon + 1):
        states[t + 1] = states[t]
        if live.size == 0:
            states[t + 2:] = states[t + 1]
            break
        o = _sampling.draw(table, s, rng.random(live.size))
        actions[t, live] = table.action.take(o)
        s = table.next_state.take(o)
        states[t + 1, live] = s
        stopped = mdp.absorbing.take(s)
        if np.count_nonzero(stopped):
            lengths[live[stopped]] = t + 1
            keep = ~stopped
            live, s = live[keep], s[keep]
    return Trajectories._sampled(states.T, actions.T, lengths, mdp.r)


def _policy_table(mdp: FiniteMDP, policy: TabularPolicy, theta) -> np.ndarray:
    pi = policy.probs(theta)
    if pi.shape != (mdp.n_states, mdp.n_actions):
        raise ValueError(
            f"policy gives probabilities of shape {pi.shape}, but the MDP has "
            f"(S, A) = ({mdp.n_states}, {mdp.n_actions})"
        )
    return pi


def _check_indices(arr, name: str, upper: int, ndim: int) -> np.ndarray:
    return check_indices(arr, name, upper, ndim).astype(np.intp)


def trajectory_probability(
    mdp: FiniteMDP, policy: TabularPolicy, theta, states, actions, log: bool = False, mask=None
) -> np.ndarray:
    r"""Fact 1: :math:`p_\theta(\tau_H) = \rho(s_0) \prod_{t=0}^{H} \pi_\theta(a_t \mid s_t) P(s_{t+1} \mid s_t, a_t)`.

    Parameters
    ----------
    mdp : FiniteMDP
    policy : TabularPolicy
    theta : numpy.ndarray, shape ``policy.shape``
    states : array_like of int, shape (n, H + 2)
    actions : array_like of int, shape (n, H + 1)
    log : bool
        Return :math:`\log p_\theta(\tau_H)` (a sum of logs, ``-inf`` for an impossible
        trajectory) instead of the probability.
    mask : array_like of bool, shape (n, H + 1), optional
        Leave out the factors of the steps where ``mask`` is ``False``: with the mask
        of :func:`sample_trajectories` this is the probability of the trajectory up to
        the absorbing state it stopped in.

    Returns
    -------
    numpy.ndarray, shape (n,)
    """
    states = _check_indices(states, "states", mdp.n_states, 2)
    actions = _check_indices(actions, "actions", mdp.n_actions, 2)
    if states.shape != (actions.shape[0], actions.shape[1] + 1):
        raise ValueError(
            f"states must have shape (n, H + 2) = {(actions.shape[0], actions.shape[1] + 1)} "
            f"to match actions of shape {actions.shape}, got {states.shape}"
        )
    pi = _policy_table(mdp, policy, theta)
    s, a, s_next = states[:, :-1], actions, states[:, 1:]
    with np.errstate(divide="ignore"):
        terms = np.log(pi[s, a]) + np.log(mdp.P[s, a, s_next])
        log_rho = np.log(mdp.rho[states[:, 0]])
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != actions.shape:
            raise ValueError(f"mask must have the shape {actions.shape} of actions, got {mask.shape}")
        terms = np.where(mask, terms, 0.0)
    logp = log_rho + terms.sum(axis=1)
    return logp if log else np.exp(logp)


def _policy_kernel(mdp: FiniteMDP, policy: TabularPolicy, theta) -> tuple[np.ndarray, np.ndarray]:
    r"""The policy table ``pi`` (S, A) and the state kernel ``P_pi`` (S, S).

    :math:`P_\pi(s, s') = \sum_a \pi_\theta(a \mid s) P(s' \mid s, a)`.
    """
    pi = _policy_table(mdp, policy, theta)
    return pi, np.einsum("sa,sax->sx", pi, mdp.P)


def state_distributions(mdp: FiniteMDP, policy: TabularPolicy, theta, horizon: int) -> np.ndarray:
    r"""The marginals :math:`d_t(s) = \Pr(s_t = s)` for :math:`t = 0, \dots, H`.

    :math:`d_0 = \rho` and :math:`d_{t+1}(s') = \sum_{s, a} d_t(s)\, \pi_\theta(a \mid s)\, P(s' \mid s, a)`.

    Returns
    -------
    numpy.ndarray, shape (H + 1, S)
    """
    horizon = _check_horizon(horizon)
    _, P_pi = _policy_kernel(mdp, policy, theta)
    return _state_distributions(mdp, P_pi, horizon)


def _state_distributions(mdp: FiniteMDP, P_pi: np.ndarray, horizon: int) -> np.ndarray:
    d = np.empty((horizon + 1, mdp.n_states))
    d[0] = mdp.rho
    for t in range(horizon):
        d[t + 1] = d[t] @ P_pi
    return d


def policy_values(mdp: FiniteMDP, policy: TabularPolicy, theta, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    r"""Finite-horizon values of a fixed policy by backward recursion.

    With :math:`V_{H+1} = 0` and, for :math:`t = H, \dots, 0`,

    .. math::

        Q_t(s, a) = r(s, a) + \gamma \sum_{s'} P(s' \mid s, a) V_{t+1}(s'), \qquad
        V_t(s) = \sum_a \pi_\theta(a \mid s) Q_t(s, a),

    so that :math:`V_t(s) = \mathbb E[\sum_{k=t}^{H} \gamma^{k-t} r(s_k, a_k) \mid s_t = s]`.

    Returns
    -------
    V : numpy.ndarray, shape (H + 2, S)
        :math:`V_0, \dots, V_{H+1}`.
    Q : numpy.ndarray, shape (H + 1, S, A)
        :math:`Q_0, \dots, Q_H`.
    """
    horizon = _check_horizon(horizon)
    return _policy_values(mdp, _policy_table(mdp, policy, theta), horizon)


def _policy_values(mdp: FiniteMDP, pi: np.ndarray, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    V = np.zeros((horizon + 2, mdp.n_states))
    Q = np.empty((horizon + 1, mdp.n_states, mdp.n_actions))
    discounted_P = mdp.gamma * mdp.P
    for t in range(horizon, -1, -1):
        np.add(mdp.r, discounted_P @ V[t + 1], out=Q[t])
        np.multiply(pi, Q[t]).sum(axis=1, out=V[t])
    return V, Q


def _discounted(mdp: FiniteMDP) -> None:
    if mdp.gamma >= 1.0:
        raise ValueError(
            f"the infinite-horizon objective needs a discount gamma < 1, but the MDP has gamma = {mdp.gamma}; "
            "give a horizon"
        )


def discounted_values(mdp: FiniteMDP, policy: TabularPolicy, theta) -> tuple[np.ndarray, np.ndarray]:
    r"""Infinite-horizon values of a fixed policy, for :math:`\gamma < 1`, by one linear solve.

    .. math::

        V^\pi = (I - \gamma P_\pi)^{-1} r_\pi, \qquad
        Q^\pi(s, a) = r(s, a) + \gamma \sum_{s'} P(s' \mid s, a) V^\pi(s'),

    with :math:`P_\pi(s, s') = \sum_a \pi_\theta(a \mid s) P(s' \mid s, a)` and
    :math:`r_\pi(s) = \sum_a \pi_\theta(a \mid s) r(s, a)`, so that
    :math:`V^\pi(s) = \mathbb E[\sum_{t \ge 0} \gamma^t r(s_t, a_t) \mid s_0 = s]`.

    Returns
    -------
    V : numpy.ndarray, shape (S,)
    Q : numpy.ndarray, shape (S, A)

    Raises
    ------
    ValueError
        If ``mdp.gamma`` is 1: the sum need not converge.
    """
    _discounted(mdp)
    return _discounted_values(mdp, *_policy_kernel(mdp, policy, theta))


def _discounted_values(mdp: FiniteMDP, pi: np.ndarray, P_pi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    V = np.linalg.solve(np.eye(mdp.n_states) - mdp.gamma * P_pi, np.sum(pi * mdp.r, axis=1))
    return V, mdp.r + mdp.gamma * mdp.P @ V


def discounted_visits(mdp: FiniteMDP, policy: TabularPolicy, theta) -> np.ndarray:
    r"""Discounted state visits :math:`d^\gamma(s) = \sum_{t \ge 0} \gamma^t \Pr(s_t = s)`, :math:`s_0 \sim \rho`.

    :math:`d^\gamma = (I - \gamma P_\pi^\top)^{-1} \rho`, for :math:`\gamma < 1`; it sums to
    :math:`1 / (1 - \gamma)`.

    Returns
    -------
    numpy.ndarray, shape (S,)
    """
    _discounted(mdp)
    _, P_pi = _policy_kernel(mdp, policy, theta)
    return _discounted_visits(mdp, P_pi)


def _discounted_visits(mdp: FiniteMDP, P_pi: np.ndarray) -> np.ndarray:
    return np.linalg.solve(np.eye(mdp.n_states) - mdp.gamma * P_pi.T, mdp.rho)


def expected_return(mdp: FiniteMDP, policy: TabularPolicy, theta, horizon: int | None) -> float:
    r"""The exact objective :math:`J_H(\pi_\theta) = \mathbb E[\sum_{t=0}^{H} \gamma^t r(s_t, a_t)] = \rho^\top V_0`.

    Computed by the backward recursion of :func:`policy_values` in
    :math:`O(H S^2 A)` operations, without sampling. With ``horizon=None`` it is the
    infinite-horizon objective :math:`J(\pi_\theta) = \rho^\top V^\pi` of
    :func:`discounted_values` (for :math:`\gamma < 1`).

    Returns
    -------
    float
    """
    if horizon is None:
        return float(mdp.rho @ discounted_values(mdp, policy, theta)[0])
    V, _ = policy_values(mdp, policy, theta, horizon)
    return float(mdp.rho @ V[0])
