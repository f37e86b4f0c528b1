r"""REINFORCE: gradient ascent on :math:`J_H(\pi_\theta)` with Monte Carlo gradients.

The lecture's loop is

.. code-block:: text

    θ initialized, α ← step size
    for i = 1, …, K:
        sample N trajectories τ¹, …, τᴺ ~ p_θ
        ĝ ← the REINFORCE estimate of ∇θ J_H(πθ)
        θ ← θ + α ĝ

:func:`reinforce` runs it on a :class:`~lib.mdp.FiniteMDP` (sampling with
:func:`~lib.mdp.sample_trajectories`, and recording the exact :math:`J_H` of every
iterate) or on any simulator with the Gymnasium interface ``reset(seed=...)`` /
``step(action)`` (sampling with :func:`rollout`). A vectorized simulator, one whose
``num_envs`` attribute says how many copies it steps at once, is stepped once per
time step for the whole batch.
"""

from __future__ import annotations

import numpy as np

from ._checks import as_float_array, check_generator, check_integer, check_positive
from .gradients import discounted_return, reinforce_gradient
from .mdp import FiniteMDP, Trajectories, expected_return, sample_trajectories
from .policies import Policy

__all__ = ["reinforce", "rollout"]


def _seed(rng: np.random.Generator) -> int:
    return int(rng.integers(2**31 - 1))


def rollout(env, policy: Policy, theta, horizon: int, n: int, rng: np.random.Generator) -> Trajectories:
    r"""Sample :math:`n` episodes of at most :math:`H + 1` steps from a Gymnasium-style simulator.

    After ``terminated`` (or ``truncated``) an episode is not stepped again; its
    remaining steps are masked out, with zero reward. The policy's actions reach
    the simulator with their own dtype (integers for a discrete action space, given
    to a single environment in the shape of its ``action_space``) and are recorded
    as floats. A simulator whose observations are state indices (a ``Discrete``
    observation space, as in Gymnasium's toy-text environments) is driven by a
    tabular policy such as :class:`~lib.policies.SoftmaxPolicy`: its states and
    actions are then recorded as integers, as :func:`~lib.mdp.sample_trajectories`
    records them.

    Parameters
    ----------
    env
        A simulator with ``reset(seed=int) -> (obs, info)`` and
        ``step(action) -> (obs, reward, terminated, truncated, info)``. If it has
        ``num_envs == n`` it is treated as a batch: observations of shape
        ``(n, k)`` and actions of shape ``(n, m)``.
    policy : Policy
        A policy of :mod:`lib.policies`; its :meth:`~lib.policies.Policy.sampler` draws the actions.
    theta : numpy.ndarray
    horizon : int
        :math:`H`; each episode has at most :math:`H + 1` actions.
    n : int
        Number of episodes.
    rng : numpy.random.Generator
        Seeds the simulator and draws the actions.

    Returns
    -------
    Trajectories
        ``states`` of shape ``(n, H + 2, k)`` (float), ``actions`` of shape
        ``(n, H + 1, m)``, ``rewards`` and ``mask`` of shape ``(n, H + 1)``; with
        state indices, ``states`` of shape ``(n, H + 2)`` and ``actions`` of shape
        ``(n, H + 1)``, both ``intp``.
    """
    horizon = check_integer(horizon, "horizon")
    n = check_integer(n, "n", minimum=1)
    rng = check_generator(rng)
    indexed = _indexed_observations(env)
    if getattr(env, "num_envs", None) == n:
        return _rollout_batch(env, policy, theta, horizon, n, rng, indexed)
    episodes = [_rollout_batch(_Single(env), policy, theta, horizon, 1, rng, indexed) for _ in range(n)]
    return Trajectories(
        np.concatenate([e.states for e in episodes]),
        np.concatenate([e.actions for e in episodes]),
        np.concatenate([e.rewards for e in episodes]),
        np.concatenate([e.mask for e in episodes]),
    )


def _indexed_observations(env) -> bool:
    """Whether ``env`` observes state indices: a ``Discrete`` space (an ``n`` and the shape ``()``)."""
    space = getattr(env, "single_observation_space", None) or getattr(env, "observation_space", None)
    return hasattr(space, "n") and getattr(space, "shape", None) == ()


class _Single:
    """Present a single Gymnasium environment as a batch of one."""

    num_envs = 1

    def __init__(self, env):
        self.env = env

    def reset(self, seed=None):
        obs, info = self.env.reset(seed=seed)
        return np.atleast_1d(np.asarray(obs))[None], info

    def step(self, action):
        action = np.asarray(action)[0]
        shape = getattr(getattr(self.env, "action_space", None), "shape", None)
        if shape == ():
            action = action.reshape(()).item()
        elif shape is not None and action.size == int(np.prod(shape)):
            action = action.reshape(shape)
        obs, reward, terminated, truncated, info = self.env.step(action)
        obs = np.atleast_1d(np.asarray(obs))[None]
        return obs, np.array([reward], float), np.array([terminated]), np.array([truncated]), info


def _observations(obs, n: int, indexed: bool) -> np.ndarray:
    """A batch of observations as float vectors ``(n, k)`` or, ``indexed``, state indices ``(n,)``."""
    if not indexed:
        return np.asarray(obs, float).reshape(n, -1)
    obs = np.asarray(obs).reshape(n)
    if not np.issubdtype(obs.dtype, np.integer):
        raise TypeError(f"a Discrete observation space must give integer states, got {obs.dtype}")
    return obs.astype(np.intp)


def _rollout_batch(env, policy: Policy, theta, horizon: int, n: int, rng, indexed: bool = False) -> Trajectories:
    obs, _ = env.reset(seed=_seed(rng))
    obs = _observations(obs, n, indexed)
    draw = policy.sampler(theta, obs)
    states = np.zeros((n, horizon + 2, *obs.shape[1:]), dtype=obs.dtype)
    rewards = np.zeros((n, horizon + 1))
    mask = np.zeros((n, horizon + 1), dtype=bool)
    actions = None
    alive = np.ones(n, dtype=bool)
    states[:, 0] = obs
    alive_column = alive if indexed else alive[:, None]
    for t in range(horizon + 1):
        a = np.asarray(draw(obs, rng))
        a = a.reshape(n) if indexed else a.reshape(n, -1)
        if actions is None:
            actions = np.zeros((n, horizon + 1, *a.shape[1:]), dtype=np.intp if indexed else float)
        actions[:, t] = a
        obs_next, reward, terminated, truncated, _ = env.step(a)
        obs_next = _observations(obs_next, n, indexed)
        rewards[:, t] = np.asarray(reward, float).reshape(n)
        mask[:, t] = alive
        states[:, t + 1] = np.where(alive_column, obs_next, states[:, t])
        alive &= ~(np.asarray(terminated, bool).reshape(n) | np.asarray(truncated, bool).reshape(n))
        obs = states[:, t + 1]
        if not alive.any():
            states[:, t + 2:] = states[:, t + 1: t + 2]
            break
    actions[~mask] = 0
    rewards[~mask] = 0.0
    return Trajectories(states, actions, rewards, mask)


def reinforce(
    system,
    policy: Policy,
    theta0,
    *,
    horizon: int,
    n_episodes: int,
    n_iterations: int,
    step_size: float,
    rng: np.random.Generator,
    gamma: float | None = None,
    reward_to_go: bool = False,
    baseline=None,
    progress: bool = False,
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    r"""Run REINFORCE: :math:`\theta \leftarrow \theta + \alpha \hat g` for a number of iterations.

    Parameters
    ----------
    system : FiniteMDP or Gymnasium-style simulator
    policy : Policy
        A policy of :mod:`lib.policies`.
    theta0 : numpy.ndarray, shape ``policy.shape``
        The initial :math:`\theta` (not modified).
    horizon : int
        :math:`H` of :math:`J_H`.
    n_episodes : int
        :math:`N`, trajectories per gradient estimate.
    n_iterations : int
        :math:`K`, gradient steps.
    step_size : float
        :math:`\alpha > 0`.
    rng : numpy.random.Generator
    gamma : float, optional
        The discount; taken from the MDP when ``system`` is a :class:`~lib.mdp.FiniteMDP`
        (another value raises ``ValueError``, since the exact return uses the MDP's),
        1 otherwise.
    reward_to_go, baseline
        The estimator, as in :func:`~lib.gradients.reinforce_gradient`.
    progress : bool
        Show a tqdm progress bar.

    Raises
    ------
    FloatingPointError
        If an update makes :math:`\theta` non-finite (the step size is too large).

    Notes
    -----
    After every step :math:`\theta` goes through the policy's
    :meth:`~lib.policies.Policy.project`: the :class:`~lib.policies.DirectPolicy` is projected
    back onto its simplex (projected gradient ascent); for the other policies it is the identity.

    Returns
    -------
    theta : numpy.ndarray, shape ``policy.shape``
    history : dict of numpy.ndarray, each of length K + 1
        ``"theta"``: the iterates :math:`\theta_0, \dots, \theta_K`, shape
        ``(K + 1, *policy.shape)`` (``theta`` is the last); ``"estimated_return"``: the mean
        sampled return of the batch used at each iteration (the last entry from a fresh batch at
        the final :math:`\theta`); ``"episodes"``: episodes sampled before each entry; and, for a
        :class:`~lib.mdp.FiniteMDP`, ``"exact_return"``: :math:`J_H` of each iterate. A run of
        :math:`k < K` iterations with the same generator state gives the first
        :math:`k + 1` entries of each.
    """
    horizon = check_integer(horizon, "horizon")
    n_episodes = check_integer(n_episodes, "n_episodes", minimum=1)
    n_iterations = check_integer(n_iterations, "n_iterations")
    step_size = check_positive(step_size, "step_size")
    rng = check_generator(rng)
    theta = as_float_array(theta0, "theta0", shape=policy.shape).copy()
    finite = isinstance(system, FiniteMDP)
    if gamma is None:
        gamma = system.gamma if finite else 1.0
    elif finite and gamma != system.gamma:
        raise ValueError(
            f"gamma={gamma} differs from the MDP's discount {system.gamma}; leave gamma out for a FiniteMDP"
        )

    def sample(th):
        if finite:
            return sample_trajectories(system, policy, th, horizon, n_episodes, rng)
        return rollout(system, policy, th, horizon, n_episodes, rng)

    thetas = np.empty((n_iterations + 1, *policy.shape))
    estimated = np.empty(n_iterations + 1)
    exact = np.empty(n_iterations + 1) if finite else None
    steps = range(n_iterations + 1)
    if progress:
        from tqdm.auto import tqdm

        steps = tqdm(steps, desc="REINFORCE", unit="it")
    for i in steps:
        thetas[i] = theta
        traj = sample(theta)
        estimated[i] = discounted_return(traj.rewards, gamma).mean()
        if finite:
            exact[i] = expected_return(system, policy, theta, horizon)
        if i == n_iterations:
            break
        grad = reinforce_gradient(traj, policy, theta, gamma, reward_to_go=reward_to_go, baseline=baseline)
        theta = theta + step_size * grad
        if not np.all(np.isfinite(theta)):
            raise FloatingPointError(
                f"REINFORCE diverged at iteration {i}: theta is no longer finite; try a smaller step_size"
            )
        theta = policy.project(theta)
    history = {
        "theta": thetas,
        "estimated_return": estimated,
        "episodes": n_episodes * np.arange(n_iterations + 1),
    }
    if finite:
        history["exact_return"] = exact
    return theta, history
