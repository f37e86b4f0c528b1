"""Tests of :mod:`lib.training`: the REINFORCE loop and rollouts of Gymnasium-style simulators.

The loop is checked step by step (one iteration is θ₀ + α ĝ with ĝ from the same
draws), on the gridworld it raises the exact J_H at a fixed seed, and its history
has the documented shapes. Rollouts are checked for shapes, for the mask after an
episode ends, and for rewards that match each simulator's reward formula.
"""

from __future__ import annotations

import functools
import math

import gymnasium as gym
import numpy as np
import pytest
from _enumerate import random_mdp

from lib import (
    DirectPolicy,
    FiniteMDP,
    GaussianPolicy,
    SoftmaxPolicy,
    backward_recursion,
    discounted_return,
    exact_policy_gradient,
    expected_return,
    gridworld,
    reinforce,
    reinforce_gradient,
    rollout,
    sample_trajectories,
    state_distributions,
)
from lib.pendulum import PendulumBalanceEnv

# --- the loop on finite MDPs ----------------------------------------------------------


def test_one_iteration_is_theta_plus_step_size_times_the_estimate():
    mdp = random_mdp(np.random.default_rng(0), 3, 2)
    policy = SoftmaxPolicy(3, 2)
    theta0 = np.random.default_rng(1).standard_normal((3, 2))
    theta, history = reinforce(mdp, policy, theta0, horizon=4, n_episodes=30, n_iterations=1, step_size=0.7,
                               rng=np.random.default_rng(2), reward_to_go=True, baseline=0.5)
    rng = np.random.default_rng(2)
    traj = sample_trajectories(mdp, policy, theta0, 4, 30, rng)
    g = reinforce_gradient(traj, policy, theta0, mdp.gamma, reward_to_go=True, baseline=0.5)
    np.testing.assert_allclose(theta, theta0 + 0.7 * g, rtol=1e-14)
    assert history["estimated_return"][0] == pytest.approx(discounted_return(traj.rewards, mdp.gamma).mean())


def test_reinforce_improves_j_on_the_gridworld_and_history_has_the_documented_shapes():
    mdp = gridworld(0.1)
    policy = SoftmaxPolicy(16, 4)
    theta0 = policy.init(np.random.default_rng(0))
    K, N, H = 40, 50, 12
    theta, history = reinforce(mdp, policy, theta0, horizon=H, n_episodes=N, n_iterations=K, step_size=5.0,
                               rng=np.random.default_rng(3), reward_to_go=True, baseline="mean")
    assert set(history) == {"theta", "estimated_return", "exact_return", "episodes"}
    for key in ("estimated_return", "exact_return", "episodes"):
        assert history[key].shape == (K + 1,)
    assert history["theta"].shape == (K + 1, 16, 4)
    np.testing.assert_array_equal(history["theta"][0], theta0)
    np.testing.assert_array_equal(history["theta"][-1], theta)
    exact = [expected_return(mdp, policy, th, H) for th in history["theta"]]
    np.testing.assert_allclose(history["exact_return"], exact, rtol=1e-14)
    np.testing.assert_array_equal(history["episodes"], N * np.arange(K + 1))
    assert history["exact_return"][0] == pytest.approx(expected_return(mdp, policy, theta0, H), rel=1e-14)
    assert history["exact_return"][-1] == pytest.approx(expected_return(mdp, policy, theta, H), rel=1e-14)
    assert history["exact_return"][-1] > history["exact_return"][0] + 0.1
    np.testing.assert_array_equal(theta0, policy.init(np.random.default_rng(0)))
    V, _ = backward_recursion(mdp.P, mdp.r, H + 1, gamma=mdp.gamma)
    J_opt = mdp.rho @ V[0]
    assert np.all(history["exact_return"] <= J_opt + 1e-12)
    assert history["exact_return"][-1] > 0.8 * J_opt


@pytest.mark.parametrize("k", [0, 1, 7])
def test_a_shorter_run_from_the_same_seed_gives_the_first_entries_of_the_history(k):
    mdp = random_mdp(np.random.default_rng(5), 4, 3)
    policy = SoftmaxPolicy(4, 3)
    options = {"horizon": 5, "n_episodes": 12, "step_size": 0.8, "reward_to_go": True}
    _, full = reinforce(mdp, policy, np.zeros(policy.shape), n_iterations=10, rng=np.random.default_rng(6),
                        **options)
    theta_k, short = reinforce(mdp, policy, np.zeros(policy.shape), n_iterations=k,
                               rng=np.random.default_rng(6), **options)
    np.testing.assert_array_equal(theta_k, full["theta"][k])
    for key, values in short.items():
        np.testing.assert_array_equal(values, full[key][: k + 1], err_msg=key)


def test_reinforce_with_the_direct_policy_stays_on_the_simplex():
    mdp = gridworld(0.0)
    policy = DirectPolicy(16, 4)
    theta0 = np.full((16, 4), 0.25)
    theta, history = reinforce(mdp, policy, theta0, horizon=10, n_episodes=40, n_iterations=20, step_size=0.5,
                               rng=np.random.default_rng(4))
    assert np.all(theta >= 0)
    np.testing.assert_allclose(theta.sum(axis=1), 1.0, atol=1e-12)
    assert history["exact_return"][-1] > history["exact_return"][0] + 0.3
    assert np.all(history["exact_return"] <= 0.9**5 + 1e-12)


def test_estimated_returns_are_unbiased_for_a_fixed_policy():
    """With n_iterations = 0 the single entry is the mean of N sampled returns: within 4 standard errors of J."""
    mdp = random_mdp(np.random.default_rng(5), 3, 2)
    policy = SoftmaxPolicy(3, 2)
    theta0 = np.zeros((3, 2))
    estimates = []
    for seed in range(200):
        theta, h = reinforce(mdp, policy, theta0, horizon=3, n_episodes=20, n_iterations=0, step_size=1.0,
                             rng=np.random.default_rng(seed))
        np.testing.assert_array_equal(theta, theta0)
        assert h["estimated_return"].shape == (1,)
        estimates.append(h["estimated_return"][0])
    J = expected_return(mdp, policy, theta0, 3)
    assert abs(np.mean(estimates) - J) < 4 * np.std(estimates, ddof=1) / math.sqrt(len(estimates))


def test_reinforce_progress_bar_gives_the_same_result():
    mdp = gridworld(0.1)
    policy = SoftmaxPolicy(16, 4)
    kwargs = {"horizon": 6, "n_episodes": 10, "n_iterations": 3, "step_size": 1.0}
    a, ha = reinforce(mdp, policy, np.zeros((16, 4)), rng=np.random.default_rng(6), progress=True, **kwargs)
    b, hb = reinforce(mdp, policy, np.zeros((16, 4)), rng=np.random.default_rng(6), **kwargs)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(ha["exact_return"], hb["exact_return"])


# --- rollouts -------------------------------------------------------------------------


def _check_masks(traj, horizon):
    """True on a prefix of every row; after it zero rewards and actions and a frozen state."""
    n = traj.rewards.shape[0]
    lengths = traj.mask.sum(axis=1)
    np.testing.assert_array_equal(traj.mask, np.arange(horizon + 1)[None, :] < lengths[:, None])
    for i in range(n):
        L = lengths[i]
        assert np.all(traj.rewards[i, L:] == 0) and np.all(traj.actions[i, L:] == 0)
        np.testing.assert_array_equal(traj.states[i, L + 1 :], np.broadcast_to(traj.states[i, L],
                                                                            traj.states[i, L + 1 :].shape))
    return lengths


@pytest.mark.parametrize("vectorized", [True, False], ids=["batch", "one-at-a-time"])
def test_rollout_on_the_pendulum_has_documented_shapes_masks_and_rewards(vectorized):
    n, H = 8, 30
    env = PendulumBalanceEnv(num_envs=n if vectorized else 1, init_std=(0.3, 0.5), max_angle=0.5)
    policy = GaussianPolicy(2, 1)
    theta = policy.pack([[0.5, 0.0]], [0.0], [math.log(0.5)])
    traj = rollout(env, policy, theta, H, n, np.random.default_rng(7))
    assert traj.states.shape == (n, H + 2, 2) and traj.actions.shape == (n, H + 1, 1)
    assert traj.rewards.shape == (n, H + 1) and traj.mask.shape == (n, H + 1)
    assert traj.rewards.dtype == np.float64 and traj.mask.dtype == bool
    lengths = _check_masks(traj, H)
    assert np.any(lengths < H + 1), "some pendulum must fall for the mask to be tested"
    for i in range(n):
        L = lengths[i]
        angles = np.abs(traj.states[i, 1 : L + 1, 0])
        assert np.all(angles[:-1] <= 0.5)
        if L < H + 1:
            assert angles[-1] > 0.5
        s, u = traj.states[i, :L], traj.actions[i, :L, 0]
        by_hand = 1.0 - (s[:, 0] ** 2 + 0.1 * s[:, 1] ** 2 + 0.01 * u**2) / 0.5**2
        np.testing.assert_allclose(traj.rewards[i, :L], by_hand, rtol=1e-12)


def _rollout_by_hand(env, policy, theta, horizon, n, rng):
    """The documented rollout through the public ``sample`` and ``step``, recording each episode only while alive."""
    obs, _ = env.reset(seed=int(rng.integers(2**31 - 1)))
    states = np.zeros((n, horizon + 2, obs.shape[1]))
    actions = np.zeros((n, horizon + 1, policy.action_dim))
    rewards, mask = np.zeros((n, horizon + 1)), np.zeros((n, horizon + 1), dtype=bool)
    states[:, 0] = obs
    alive = np.ones(n, dtype=bool)
    for t in range(horizon + 1):
        a = policy.sample(theta, states[:, t], rng)
        obs, reward, terminated, truncated, _ = env.step(a)
        for i in range(n):
            states[i, t + 1] = obs[i] if alive[i] else states[i, t]
            if alive[i]:
                actions[i, t], rewards[i, t], mask[i, t] = a[i], reward[i], True
                alive[i] = not (terminated[i] or truncated[i])
        if not alive.any():
            states[:, t + 2 :] = states[:, t + 1 : t + 2]
            break
    return states, actions, rewards, mask


@pytest.mark.parametrize(
    ("gain", "horizon", "survivors"),
    [((-9.0, -1.0), 0, 9), ((-9.0, -1.0), 60, 2), ((-4.0, -1.0), 60, 0)],
    ids=["one-step", "some-fall", "all-fall"],
)
def test_rollout_on_the_pendulum_equals_a_loop_over_the_public_sample_and_step_exactly(gain, horizon, survivors):
    policy = GaussianPolicy(2, 1)
    theta = policy.pack([gain], [0.0], [0.0])
    traj = rollout(PendulumBalanceEnv(num_envs=9, init_std=(0.3, 0.5)), policy, theta, horizon, 9,
                   np.random.default_rng(12))
    by_hand = _rollout_by_hand(PendulumBalanceEnv(num_envs=9, init_std=(0.3, 0.5)), policy, theta, horizon, 9,
                               np.random.default_rng(12))
    for got, want in zip((traj.states, traj.actions, traj.rewards, traj.mask), by_hand, strict=True):
        np.testing.assert_array_equal(got, want)
    assert traj.mask[:, -1].sum() == survivors


class _CheckedGaussian:
    """A Gaussian policy whose sampler calls the checked ``sample`` at every step."""

    def __init__(self, policy):
        self.policy = policy

    def sample(self, theta, states, rng):
        return self.policy.sample(theta, states, rng)

    def sampler(self, theta, states):
        return functools.partial(self.sample, theta)


@pytest.mark.parametrize("state_dependent_std", [False, True], ids=["fixed-std", "state-std"])
def test_rollout_of_a_policy_without_a_fast_path_draws_the_same_episodes(state_dependent_std):
    policy = GaussianPolicy(2, 1, state_dependent_std)
    gain = [[1.0, -0.5]] if state_dependent_std else None
    theta = policy.pack([[-2.0, -0.5]], [0.0], [0.0], gain)
    fast = rollout(PendulumBalanceEnv(num_envs=7), policy, theta, 40, 7, np.random.default_rng(13))
    plain = rollout(PendulumBalanceEnv(num_envs=7), _CheckedGaussian(policy), theta, 40, 7,
                    np.random.default_rng(13))
    for field in ("states", "actions", "rewards", "mask"):
        np.testing.assert_array_equal(getattr(fast, field), getattr(plain, field))


def test_rollout_on_gymnasium_pendulum_truncates_and_matches_its_cost():
    env = gym.make("Pendulum-v1", max_episode_steps=6)
    policy = GaussianPolicy(3, 1)
    rng = np.random.default_rng(8)
    theta = policy.pack(0.3 * rng.standard_normal((1, 3)), [0.0], [0.0])
    H, n = 9, 4
    traj = rollout(env, policy, theta, H, n, np.random.default_rng(9))
    assert traj.states.shape == (n, H + 2, 3) and traj.actions.shape == (n, H + 1, 1)
    lengths = _check_masks(traj, H)
    np.testing.assert_array_equal(lengths, 6)
    for i in range(n):
        cos, sin, vel = traj.states[i, :6].T
        angle = np.arctan2(sin, cos)
        u = np.clip(traj.actions[i, :6, 0], -2.0, 2.0)
        np.testing.assert_allclose(traj.rewards[i, :6], -(angle**2 + 0.1 * vel**2 + 0.001 * u**2), rtol=1e-5,
                                   atol=1e-6)
    assert len({tuple(traj.states[i, 0]) for i in range(n)}) == n


def test_rollout_on_frozen_lake_records_state_indices_with_the_exact_return_and_length():
    """A toy-text environment with a tabular policy: integer records, and the exact J_H and mean length."""
    H, n = 30, 3000
    env = gym.make("FrozenLake-v1", is_slippery=True, max_episode_steps=H + 1)
    mdp = FiniteMDP.from_gymnasium(env, gamma=1.0)
    policy = SoftmaxPolicy(16, 4)
    theta = policy.init(np.random.default_rng(0), scale=1.0)
    traj = rollout(env, policy, theta, H, n, np.random.default_rng(1))
    assert traj.states.shape == (n, H + 2) and traj.actions.shape == (n, H + 1)
    assert traj.states.dtype == traj.actions.dtype == np.intp
    lengths = _check_masks(traj, H)
    assert np.all(mdp.absorbing[traj.states[np.arange(n), lengths]] | (lengths == H + 1))
    success = expected_return(mdp, policy, theta, H)
    mean_length = state_distributions(mdp, policy, theta, H)[:, ~mdp.absorbing].sum()
    returns = traj.rewards.sum(axis=1)
    assert abs(returns.mean() - success) < 4 * math.sqrt(success * (1 - success) / n)
    assert abs(lengths.mean() - mean_length) < 4 * lengths.std() / math.sqrt(n)


def test_reinforce_gradient_from_frozen_lake_rollouts_is_the_exact_gradient_within_its_error():
    H = 20
    env = gym.make("FrozenLake-v1", is_slippery=True, max_episode_steps=H + 1)
    mdp = FiniteMDP.from_gymnasium(env, gamma=1.0)
    policy = SoftmaxPolicy(16, 4)
    theta = policy.init(np.random.default_rng(2), scale=1.0)
    rng = np.random.default_rng(3)
    batches = np.array([reinforce_gradient(rollout(env, policy, theta, H, 100, rng), policy, theta, 1.0)
                        for _ in range(30)])
    se = batches.std(axis=0, ddof=1) / math.sqrt(len(batches))
    exact = exact_policy_gradient(mdp, policy, theta, H)
    varying = se > 0
    assert np.all(np.abs(batches.mean(axis=0) - exact)[varying] < 4.5 * se[varying])
    np.testing.assert_array_equal(batches.mean(axis=0)[~varying], 0.0)


def test_reinforce_trains_a_tabular_policy_on_a_toy_text_environment():
    env = gym.make("FrozenLake-v1", is_slippery=False, max_episode_steps=16)
    policy = SoftmaxPolicy(16, 4)
    theta, history = reinforce(env, policy, np.zeros(policy.shape), horizon=15, n_episodes=20, n_iterations=5,
                               step_size=1.0, rng=np.random.default_rng(4))
    assert theta.shape == (16, 4) and np.all(np.isfinite(theta))
    assert history["estimated_return"].shape == (6,) and "exact_return" not in history
    assert history["theta"].shape == (6, 16, 4)


class _LinearThreshold:
    """A deterministic discrete policy for CartPole: push right (1) when θ · s > 0."""

    def sample(self, theta, states, rng):
        return (np.asarray(states) @ theta > 0).astype(np.int64)

    def sampler(self, theta, states):
        return functools.partial(self.sample, theta)


def test_rollout_on_gymnasium_cartpole_masks_after_termination():
    """CartPole ends when |x| > 2.4 or |angle| > 12°; every step before pays 1."""
    env = gym.make("CartPole-v1")
    theta = np.random.default_rng(10).standard_normal(4) * [0.0, 0.0, -1.0, -1.0] - [0, 0, 0.5, 0.5]
    H, n = 60, 5
    traj = rollout(env, _LinearThreshold(), theta, H, n, np.random.default_rng(11))
    assert traj.states.shape == (n, H + 2, 4) and traj.actions.shape == (n, H + 1, 1)
    lengths = _check_masks(traj, H)
    assert np.all(lengths < H + 1), "this policy pushes the pole over"
    for i in range(n):
        L = lengths[i]
        np.testing.assert_array_equal(traj.rewards[i, :L], 1.0)
        out = (np.abs(traj.states[i, 1 : L + 1, 0]) > 2.4) | (np.abs(traj.states[i, 1 : L + 1, 2]) > 12 * np.pi / 180)
        assert out[-1] and not out[:-1].any()
        assert set(np.unique(traj.actions[i, :L])) <= {0.0, 1.0}


class _IntRewardEnv:
    """A one-dimensional walk that pays an int8 reward of 100 per step and ends after 4 steps."""

    def reset(self, seed=None):
        self.t = 0
        return np.array([0.0]), {}

    def step(self, action):
        self.t += 1
        return np.array([float(self.t)]), np.int8(100), self.t >= 4, False, {}


def test_rollout_accumulates_integer_rewards_in_float64():
    policy = GaussianPolicy(1, 1)
    traj = rollout(_IntRewardEnv(), policy, policy.init(np.random.default_rng(0)), 9, 3, np.random.default_rng(1))
    assert traj.rewards.dtype == np.float64
    np.testing.assert_array_equal(traj.rewards[:, :4], 100.0)
    np.testing.assert_array_equal(discounted_return(traj.rewards, 1.0), 400.0)
    np.testing.assert_array_equal(traj.mask.sum(axis=1), 4)


def test_reinforce_trains_a_gaussian_policy_on_the_pendulum():
    env = PendulumBalanceEnv(num_envs=64)
    policy = GaussianPolicy(2, 1)
    theta0 = policy.init(np.random.default_rng(0))
    theta, history = reinforce(env, policy, theta0, horizon=40, n_episodes=64, n_iterations=30, step_size=0.05,
                               rng=np.random.default_rng(1), reward_to_go=True, baseline="mean")
    assert set(history) == {"theta", "estimated_return", "episodes"}
    assert history["estimated_return"].shape == (31,) and history["theta"].shape == (31, *policy.shape)
    big = PendulumBalanceEnv(num_envs=1000)

    def mean_return(th):
        return discounted_return(rollout(big, policy, th, 40, 1000, np.random.default_rng(2)).rewards, 1.0).mean()

    assert mean_return(theta) > mean_return(theta0) + 1.0
    W = policy.unpack(theta)[0]
    assert W[0, 0] < 0, "the learned feedback pushes against the angle"


# --- bad input ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"horizon": -1}, ValueError, "horizon"),
        ({"n_episodes": 0}, ValueError, "n_episodes"),
        ({"n_iterations": -1}, ValueError, "n_iterations"),
        ({"step_size": 0.0}, ValueError, "step_size"),
        ({"step_size": float("nan")}, ValueError, "step_size"),
        ({"rng": 3}, TypeError, "rng"),
        ({"horizon": 2.5}, TypeError, "horizon"),
        ({"gamma": 0.5}, ValueError, "gamma"),
    ],
)
def test_reinforce_rejects_bad_arguments(kwargs, error, match):
    args = {"horizon": 3, "n_episodes": 5, "n_iterations": 2, "step_size": 0.1, "rng": np.random.default_rng(0)}
    args.update(kwargs)
    with pytest.raises(error, match=match):
        reinforce(gridworld(), SoftmaxPolicy(16, 4), np.zeros((16, 4)), **args)


def test_reinforce_and_rollout_reject_bad_theta_and_sizes():
    with pytest.raises(ValueError, match="theta0 must have shape"):
        reinforce(gridworld(), SoftmaxPolicy(16, 4), np.zeros((4, 16)), horizon=3, n_episodes=5, n_iterations=1,
                  step_size=0.1, rng=np.random.default_rng(0))
    policy = GaussianPolicy(2, 1)
    env = PendulumBalanceEnv(num_envs=2)
    with pytest.raises(ValueError, match="n must be"):
        rollout(env, policy, policy.init(np.random.default_rng(0)), 5, 0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="horizon"):
        rollout(env, policy, policy.init(np.random.default_rng(0)), -1, 2, np.random.default_rng(0))
    with pytest.raises(TypeError, match="rng"):
        rollout(env, policy, policy.init(np.random.default_rng(0)), 5, 2, None)
    with pytest.raises(ValueError, match="theta must be finite"):
        rollout(env, policy, np.array([0.0, np.nan, 0.0, 0.0]), 5, 2, np.random.default_rng(0))
    wide = GaussianPolicy(3, 1)
    with pytest.raises(ValueError, match=r"states must have shape \(n, 3\), got shape \(2, 2\)"):
        rollout(env, wide, wide.init(np.random.default_rng(0)), 5, 2, np.random.default_rng(0))


def test_reinforce_reports_divergence_with_the_iteration_and_a_hint():
    policy = GaussianPolicy(2, 1)
    env = PendulumBalanceEnv(num_envs=20)
    with pytest.raises(FloatingPointError, match=r"diverged at iteration 0.*step_size"), np.errstate(all="ignore"):
        reinforce(env, policy, policy.init(np.random.default_rng(0)), horizon=20, n_episodes=20, n_iterations=3,
                  step_size=1e308, rng=np.random.default_rng(0))
