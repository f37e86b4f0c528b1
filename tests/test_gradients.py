"""Tests of :mod:`lib.gradients` against exact answers.

* :func:`lib.exact_policy_gradient` against central finite differences of
  :func:`lib.expected_return`, and on a softmax bandit against the closed form
  π(b) (R(b) − J).
* The REINFORCE estimators' exact expectations, Σ_τ p_θ(τ) ĝ(τ) over every trajectory
  of a small MDP (S = 3, A = 2, H = 2), against the exact gradient; and the known wrong
  variants, built here from the trajectories and the scores, against it too: they
  must differ.
* The Monte Carlo estimate: unbiased within a few standard errors, and its error
  falling like N^(-1/2).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from _enumerate import (
    all_trajectories,
    as_batch,
    central_gradient,
    directional_derivative,
    expectation,
    fact1,
    random_mdp,
)
from hypothesis import given, settings
from hypothesis import strategies as st

from lib import (
    DirectPolicy,
    FiniteMDP,
    NeuralSoftmaxPolicy,
    SoftmaxPolicy,
    Trajectories,
    discounted_return,
    exact_policy_gradient,
    expected_return,
    gradients,
    reinforce_gradient,
    reward_to_go,
    sample_trajectories,
)
from lib.evidence import central_differences

S, A, H = 3, 2, 2
GAMMA = 0.8


def _random_problem(n_s: int, n_a: int, gamma: float, seed: int, family: str):
    """A random MDP, a policy of ``family`` on it and its parameters, drawn from ``seed``; and the
    generator, to draw more."""
    rng = np.random.default_rng(seed)
    mdp = random_mdp(rng, n_s, n_a, gamma=gamma)
    if family == "softmax":
        policy, theta = SoftmaxPolicy(n_s, n_a), 2 * rng.standard_normal((n_s, n_a))
    elif family == "neural":
        policy = NeuralSoftmaxPolicy(rng.standard_normal((n_s, 2)), n_a, hidden=3)
        theta = rng.standard_normal(policy.shape)
    else:
        policy, theta = DirectPolicy(n_s, n_a), rng.dirichlet(np.ones(n_a) * 2, size=n_s) * 0.9 + 0.1 / n_a
    return rng, mdp, policy, theta


def _policy(kind: str, rng: np.random.Generator):
    if kind == "direct":
        policy = DirectPolicy(S, A)
        return policy, 0.8 * policy.init(rng) + 0.2 / A
    if kind == "softmax":
        return SoftmaxPolicy(S, A), rng.standard_normal((S, A))
    policy = NeuralSoftmaxPolicy(rng.standard_normal((S, 2)), A, hidden=3)
    return policy, rng.standard_normal(policy.shape)


KINDS = ["direct", "softmax", "neural"]
MDPS = {"no-absorbing": (), "absorbing": (2,)}


@pytest.fixture(params=KINDS)
def kind(request):
    return request.param


# --- exact gradient against finite differences ----------------------------------------


@pytest.mark.parametrize("horizon", [0, 1, 4, None], ids=["H=0", "H=1", "H=4", "infinite"])
@pytest.mark.parametrize("absorbing", MDPS.values(), ids=MDPS.keys())
@pytest.mark.parametrize("kind", ["softmax", "neural"])
def test_exact_gradient_equals_finite_differences_of_expected_return(kind, horizon, absorbing):
    rng = np.random.default_rng(0)
    mdp = random_mdp(rng, S, A, gamma=GAMMA, absorbing=absorbing)
    policy, theta = _policy(kind, rng)
    grad = exact_policy_gradient(mdp, policy, theta, horizon)
    assert grad.shape == policy.shape
    fd = central_gradient(lambda th: expected_return(mdp, policy, th, horizon), theta)
    np.testing.assert_allclose(grad, fd, atol=1e-6, rtol=0)
    assert np.abs(grad).max() > 1e-3


@pytest.mark.parametrize("horizon", [0, 1, 4, None], ids=["H=0", "H=1", "H=4", "infinite"])
@pytest.mark.parametrize("absorbing", MDPS.values(), ids=MDPS.keys())
def test_exact_gradient_of_direct_policy_along_tangent_directions(horizon, absorbing):
    rng = np.random.default_rng(1)
    mdp = random_mdp(rng, S, A, gamma=GAMMA, absorbing=absorbing)
    policy, theta = _policy("direct", rng)
    grad = exact_policy_gradient(mdp, policy, theta, horizon)
    for _ in range(6):
        d = rng.standard_normal((S, A))
        d -= d.mean(axis=1, keepdims=True)
        fd = directional_derivative(lambda th: expected_return(mdp, policy, th, horizon), theta, d)
        assert np.sum(grad * d) == pytest.approx(fd, abs=1e-6)


def test_exact_gradient_of_direct_policy_is_sum_of_discounted_occupancy_times_q():
    """On a one-step problem (H = 0) ∂J/∂θ_{s,a} = ρ(s) r(s, a), by hand."""
    rng = np.random.default_rng(2)
    mdp = random_mdp(rng, S, A)
    policy, theta = _policy("direct", rng)
    np.testing.assert_allclose(exact_policy_gradient(mdp, policy, theta, 0), mdp.rho[:, None] * mdp.r, rtol=1e-14)


@settings(max_examples=40, deadline=None)
@given(
    st.integers(1, 4),
    st.integers(1, 3),
    st.integers(0, 4),
    st.floats(0.05, 1.0),
    st.integers(0, 2**32 - 1),
    st.sampled_from(["softmax", "neural", "direct"]),
)
def test_exact_gradient_equals_finite_differences_on_random_problems(n_s, n_a, horizon, gamma, seed, family):
    rng, mdp, policy, theta = _random_problem(n_s, n_a, gamma, seed, family)
    grad = exact_policy_gradient(mdp, policy, theta, horizon)
    assert grad.shape == policy.shape and np.all(np.isfinite(grad))

    def J(th):
        return expected_return(mdp, policy, th, horizon)

    if family == "direct":
        d = rng.standard_normal((n_s, n_a))
        d -= d.mean(axis=1, keepdims=True)
        assert np.sum(grad * d) == pytest.approx(directional_derivative(J, theta, d), abs=1e-6)
    else:
        np.testing.assert_allclose(grad, central_gradient(J, theta), atol=1e-6, rtol=0)


# --- exact expectations of the estimators ---------------------------------------------


def _enumerated(kind: str, absorbing: tuple, seed: int = 3):
    rng = np.random.default_rng(seed)
    mdp = random_mdp(rng, S, A, gamma=GAMMA, absorbing=absorbing)
    policy, theta = _policy(kind, rng)
    states, actions = all_trajectories(S, A, H)
    p = fact1(mdp, policy.probs(theta), states, actions)
    return mdp, policy, theta, p, as_batch(mdp, states, actions), rng


ESTIMATORS = {
    "total-return": {},
    "reward-to-go": {"reward_to_go": True},
    "state-baseline": {"baseline": np.array([0.7, -1.3, 2.1])},
    "time-state-baseline": {"reward_to_go": True, "baseline": np.arange(float((H + 1) * S)).reshape(H + 1, S) - 4},
    "constant-baseline": {"baseline": 3.5},
    "rtg-constant-baseline": {"reward_to_go": True, "baseline": -2.0},
}


def _tangent(kind: str, g: np.ndarray) -> np.ndarray:
    """For the direct policy only the part tangent to the simplex is defined: remove each row's mean.

    In free coordinates the score e_{sa}/θ_{sa} of the direct policy has conditional mean
    Σ_a e_{sa} = (row of ones) ≠ 0, so estimators that differ by terms of that form
    (total return against reward-to-go, baselines) agree only up to a constant per row;
    a constant per row changes neither a directional derivative along the simplex nor
    the Euclidean projection of θ + α g onto it.
    """
    return g - g.mean(axis=-1, keepdims=True) if kind == "direct" else g


@pytest.mark.parametrize("estimator", ESTIMATORS.keys())
@pytest.mark.parametrize("absorbing", MDPS.values(), ids=MDPS.keys())
def test_reinforce_estimators_are_unbiased_by_enumeration(kind, estimator, absorbing):
    mdp, policy, theta, p, batch, _ = _enumerated(kind, absorbing)
    options = ESTIMATORS[estimator]
    mean = expectation(p, batch, lambda tr: reinforce_gradient(tr, policy, theta, mdp.gamma, **options))
    exact = exact_policy_gradient(mdp, policy, theta, H)
    np.testing.assert_allclose(_tangent(kind, mean), _tangent(kind, exact), atol=1e-12, rtol=0)
    assert np.abs(_tangent(kind, exact)).max() > 1e-2


@pytest.mark.parametrize("absorbing", MDPS.values(), ids=MDPS.keys())
def test_direct_policy_reward_to_go_expectation_is_the_full_exact_gradient(absorbing):
    """Without a baseline, E[reward-to-go ĝ] = Σ_t γ^t d_t(s) Q_t(s, a) in every coordinate, normal part included."""
    mdp, policy, theta, p, batch, _ = _enumerated("direct", absorbing)
    mean = expectation(p, batch, lambda tr: reinforce_gradient(tr, policy, theta, mdp.gamma, reward_to_go=True))
    np.testing.assert_allclose(mean, exact_policy_gradient(mdp, policy, theta, H), atol=1e-12, rtol=0)


def _hand_estimator(policy, theta, gamma, psi_of):
    """ĝ(τ) = Σ_t Ψ_t ∇ log π(a_t|s_t) over the sampled steps, with Ψ = psi_of(rewards, states, actions)."""

    def estimator(tr: Trajectories):
        mask = tr.mask[0]
        s, a, r = tr.states[0, :-1][mask], tr.actions[0][mask], tr.rewards[0][mask]
        scores = policy.grad_log_prob(theta, s, a)
        psi = psi_of(r, s, a, gamma)
        return np.tensordot(psi, scores, axes=1)

    return estimator


def _rtg(r, s, a, g):
    return np.array([sum(g**k * r[k] for k in range(t, len(r))) for t in range(len(r))])


WRONG = {
    "rtg-without-gamma-t": lambda r, s, a, g: np.array(
        [sum(g ** (k - t) * r[k] for k in range(t, len(r))) for t in range(len(r))]
    ),
    "rtg-skipping-r_t": lambda r, s, a, g: np.array(
        [sum(g**k * r[k] for k in range(t + 1, len(r))) for t in range(len(r))]
    ),
    "action-baseline": lambda r, s, a, g: _rtg(r, s, a, g) - np.array([g**t * (1.0 + a[t]) for t in range(len(r))]),
}


@pytest.mark.parametrize("absorbing", MDPS.values(), ids=MDPS.keys())
def test_hand_built_reward_to_go_estimator_is_unbiased(kind, absorbing):
    """The construction used for the wrong variants is right when Ψ_t = Σ_{k≥t} γ^k r_k."""
    mdp, policy, theta, p, batch, _ = _enumerated(kind, absorbing)
    mean = expectation(p, batch, _hand_estimator(policy, theta, mdp.gamma, _rtg))
    exact = exact_policy_gradient(mdp, policy, theta, H)
    np.testing.assert_allclose(_tangent(kind, mean), _tangent(kind, exact), atol=1e-12, rtol=0)


@pytest.mark.parametrize("variant", WRONG.keys())
def test_known_wrong_estimators_are_biased(kind, variant):
    mdp, policy, theta, p, batch, _ = _enumerated(kind, ())
    mean = expectation(p, batch, _hand_estimator(policy, theta, mdp.gamma, WRONG[variant]))
    exact = _tangent(kind, exact_policy_gradient(mdp, policy, theta, H))
    bias = np.linalg.norm(_tangent(kind, mean) - exact)
    assert bias > 0.05 * np.linalg.norm(exact), f"{variant}: bias {bias:.2e} is not visible"


def test_leave_one_out_mean_baseline_is_unbiased_over_all_pairs():
    """E over every pair (τ¹, τ²) of ĝ with baseline="mean", on S = A = 2, H = 1 (32² pairs)."""
    rng = np.random.default_rng(4)
    n_s, n_a, horizon = 2, 2, 1
    mdp = random_mdp(rng, n_s, n_a, gamma=GAMMA)
    policy, theta = SoftmaxPolicy(n_s, n_a), rng.standard_normal((n_s, n_a))
    states, actions = all_trajectories(n_s, n_a, horizon)
    p = fact1(mdp, policy.probs(theta), states, actions)
    batch = as_batch(mdp, states, actions)
    exact = exact_policy_gradient(mdp, policy, theta, horizon)
    for rtg in (False, True):
        total = np.zeros(policy.shape)
        for i, j in itertools.product(range(len(p)), repeat=2):
            pair = Trajectories(batch.states[[i, j]], batch.actions[[i, j]], batch.rewards[[i, j]], batch.mask[[i, j]])
            total += p[i] * p[j] * reinforce_gradient(pair, policy, theta, mdp.gamma, reward_to_go=rtg, baseline="mean")
        np.testing.assert_allclose(total, exact, atol=1e-12, rtol=0)


def test_two_action_example_of_the_lecture():
    """p(a₁) = θ on one state, H = 0: E[R(a) ∇ log p(a)] along (1, −1) is R(a₁) − R(a₂)."""
    R1, R2, th = 3.0, -1.5, 0.3
    mdp = FiniteMDP(np.ones((1, 2, 1)), r=[[R1, R2]], rho=[1.0], gamma=0.9)
    policy, theta = DirectPolicy(1, 2), np.array([[th, 1 - th]])
    states, actions = all_trajectories(1, 2, 0)
    p = fact1(mdp, theta, states, actions)
    np.testing.assert_allclose(p, [th, 1 - th])
    mean = expectation(p, as_batch(mdp, states, actions), lambda tr: reinforce_gradient(tr, policy, theta, 0.9))
    tangent = np.array([[1.0, -1.0]])
    assert np.sum(mean * tangent) == pytest.approx(R1 - R2, rel=1e-14)
    np.testing.assert_allclose(mean, [[R1, R2]], rtol=1e-14)
    assert np.sum(exact_policy_gradient(mdp, policy, theta, 0) * tangent) == pytest.approx(R1 - R2, rel=1e-14)
    fd = directional_derivative(lambda t: expected_return(mdp, policy, t, 0), theta, tangent)
    assert fd == pytest.approx(R1 - R2, rel=1e-9)


@pytest.mark.parametrize("logits", [[0.0, 2.5, 0.0], [3.0, -1.0, 0.5], [10.0, 0.0, -4.0]])
def test_softmax_bandit_gradient_is_pi_times_reward_minus_its_mean(logits):
    """One state, H = 0: ∂J/∂θ_b = π(b) (R(b) − J), with π the softmax of θ and J = Σ_b π(b) R(b)."""
    R = np.array([1.0, 0.8, 0.0])
    mdp = FiniteMDP(np.ones((1, 3, 1)), r=[R], rho=[1.0], gamma=0.9)
    weights = np.array([math.exp(x - max(logits)) for x in logits])
    pi = weights / weights.sum()
    closed_form = pi * (R - pi @ R)
    grad = exact_policy_gradient(mdp, SoftmaxPolicy(1, 3), np.array([logits]), 0)
    np.testing.assert_allclose(grad[0], closed_form, rtol=1e-12, atol=1e-15)


# --- Monte Carlo behaviour ------------------------------------------------------------


def _batches(mdp, policy, theta, horizon, n_batches, n, seed, **options):
    traj = sample_trajectories(mdp, policy, theta, horizon, n_batches * n, np.random.default_rng(seed))
    out = []
    for b in range(n_batches):
        sl = slice(b * n, (b + 1) * n)
        part = Trajectories(traj.states[sl], traj.actions[sl], traj.rewards[sl], traj.mask[sl])
        out.append(reinforce_gradient(part, policy, theta, mdp.gamma, **options))
    return np.array(out)


@pytest.mark.parametrize("options", [{}, {"reward_to_go": True, "baseline": "mean"}], ids=["total", "rtg-mean"])
def test_monte_carlo_estimate_is_unbiased_within_standard_errors(options):
    """Mean of 400 batch estimates (N = 25) within 4.5 standard errors of the exact gradient, per coordinate."""
    rng = np.random.default_rng(5)
    mdp = random_mdp(rng, S, A, gamma=GAMMA, absorbing=(2,))
    policy, theta = SoftmaxPolicy(S, A), rng.standard_normal((S, A))
    g = _batches(mdp, policy, theta, 3, 400, 25, seed=6, **options)
    exact = exact_policy_gradient(mdp, policy, theta, 3)
    se = g.std(axis=0, ddof=1) / math.sqrt(len(g))
    live = se > 0
    assert np.all(np.abs(g.mean(axis=0) - exact)[live] < 4.5 * se[live])
    np.testing.assert_allclose(g.mean(axis=0)[~live], exact[~live], atol=1e-12)
    wrong = exact + 0.1 * np.abs(exact).max()
    assert np.any(np.abs(g.mean(axis=0) - wrong) > 4.5 * se), "the check must be able to fail"


def test_monte_carlo_error_falls_like_one_over_sqrt_n():
    """Root-mean-square error over 100 batches at N = 16 … 1024; log-log slope in [-0.65, -0.35]."""
    rng = np.random.default_rng(7)
    mdp = random_mdp(rng, S, A, gamma=GAMMA)
    policy, theta = SoftmaxPolicy(S, A), rng.standard_normal((S, A))
    exact = exact_policy_gradient(mdp, policy, theta, 3)
    sizes = np.array([16, 64, 256, 1024])
    rmse = []
    for k, n in enumerate(sizes):
        g = _batches(mdp, policy, theta, 3, 100, int(n), seed=100 + k)
        rmse.append(np.sqrt(np.mean(np.sum((g - exact) ** 2, axis=(1, 2)))))
    slope = np.polyfit(np.log(sizes), np.log(rmse), 1)[0]
    assert -0.65 <= slope <= -0.35, f"slope {slope:.3f}"


# --- returns --------------------------------------------------------------------------


def test_discounted_return_and_reward_to_go_by_hand():
    rewards = np.array([[1.0, 2.0, 3.0], [0.0, -1.0, 4.0]])
    np.testing.assert_allclose(discounted_return(rewards, 0.5), [1 + 1 + 0.75, -0.5 + 1.0], rtol=1e-15)
    G = reward_to_go(rewards, 0.5)
    np.testing.assert_allclose(G, [[2.75, 1.75, 0.75], [0.5, 0.5, 1.0]], rtol=1e-15)
    np.testing.assert_allclose(G[:, 0], discounted_return(rewards, 0.5), rtol=1e-15)


def test_returns_of_integer_rewards_accumulate_in_float64():
    rewards = np.full((2, 10), 100, dtype=np.int8)
    R = discounted_return(rewards, 1.0)
    assert R.dtype == np.float64
    np.testing.assert_array_equal(R, [1000.0, 1000.0])
    assert reward_to_go(rewards, 1.0)[0, 0] == 1000.0
    traj = Trajectories(
        np.zeros((1, 3), np.uint8), np.zeros((1, 2), np.uint8), np.array([[100, 100]], np.int8), np.ones((1, 2), bool)
    )
    g = reinforce_gradient(traj, SoftmaxPolicy(1, 2), np.zeros((1, 2)), 1.0)
    np.testing.assert_allclose(g, [[200 * 0.5 * 2, -200 * 0.5 * 2]])


# --- bad input ------------------------------------------------------------------------


def _small_batch():
    mdp = random_mdp(np.random.default_rng(8), S, A)
    policy = SoftmaxPolicy(S, A)
    theta = np.zeros((S, A))
    return mdp, policy, theta, sample_trajectories(mdp, policy, theta, H, 5, np.random.default_rng(9))


@pytest.mark.parametrize("gamma", [0.0, -1.0, 1.5, float("nan")])
def test_gradients_reject_gamma_outside_zero_one(gamma):
    _, policy, theta, traj = _small_batch()
    with pytest.raises(ValueError, match="gamma"):
        reinforce_gradient(traj, policy, theta, gamma)
    with pytest.raises(ValueError, match="gamma"):
        discounted_return(traj.rewards, gamma)
    with pytest.raises(ValueError, match="gamma"):
        reward_to_go(traj.rewards, gamma)


def test_gradients_reject_bad_rewards_baselines_and_trajectories():
    mdp, policy, theta, traj = _small_batch()
    with pytest.raises(ValueError, match="rewards must have shape"):
        discounted_return(np.zeros(3), 0.9)
    with pytest.raises(ValueError, match="rewards must be finite"):
        reward_to_go([[np.nan]], 0.9)
    with pytest.raises(TypeError, match="trajectories must be"):
        reinforce_gradient(traj.states, policy, theta, 0.9)
    with pytest.raises(ValueError, match="baseline must be None"):
        reinforce_gradient(traj, policy, theta, 0.9, baseline="median")
    with pytest.raises(ValueError, match="baseline must have shape"):
        reinforce_gradient(traj, policy, theta, 0.9, baseline=np.zeros((H, S)))
    visited = int(traj.states[:, :-1].max())
    with pytest.raises(ValueError, match="one entry per state"):
        reinforce_gradient(traj, policy, theta, 0.9, baseline=np.zeros(visited))
    with pytest.raises(ValueError, match="one entry per state"):
        reinforce_gradient(traj, policy, theta, 0.9, baseline=np.zeros((H + 1, visited)))
    with pytest.raises(ValueError, match="baseline must be finite"):
        reinforce_gradient(traj, policy, theta, 0.9, baseline=np.nan)
    one = Trajectories(traj.states[:1], traj.actions[:1], traj.rewards[:1], traj.mask[:1])
    with pytest.raises(ValueError, match='baseline="mean" needs at least 2'):
        reinforce_gradient(one, policy, theta, 0.9, baseline="mean")
    with pytest.raises(ValueError, match="theta must have shape"):
        reinforce_gradient(traj, policy, np.zeros(S * A), 0.9)
    with pytest.raises(ValueError, match="theta must have shape"):
        exact_policy_gradient(mdp, policy, np.zeros((A, S)), H)
    with pytest.raises(ValueError, match="horizon"):
        exact_policy_gradient(mdp, policy, theta, -1)


# --- the variance-minimizing constant baseline (Greensmith et al. 2004) ---------------------


def _total_variance(p, returns, scores, b):
    """tr Cov[(R - b) ψ] over the enumerated trajectories, from its definition."""
    x = (returns - b)[:, None] * scores.reshape(len(p), -1)
    mean = p @ x
    return float(p @ np.sum((x - mean) ** 2, axis=1))


def test_trajectory_scores_are_the_gradient_of_log_p_by_finite_differences(kind):
    mdp, policy, theta, p, batch, _ = _enumerated(kind, ())
    scores = gradients.trajectory_scores(batch, policy, theta)
    live = p > 0

    def log_p(th):
        """log p_θ(τ) by Fact 1; the direct policy's table is its own π, in free coordinates."""
        pi = th if kind == "direct" else policy.probs(th)
        return np.log(fact1(mdp, pi, batch.states, batch.actions)[live])

    fd = central_differences(log_p, theta, eps=1e-5)
    np.testing.assert_allclose(scores[live], fd, atol=1e-7, rtol=0)


@pytest.mark.parametrize("absorbing", MDPS.values(), ids=MDPS.keys())
@pytest.mark.parametrize("kind", ["softmax", "neural"])
def test_optimal_constant_baseline_minimizes_the_exact_total_variance(kind, absorbing):
    """Over a grid of b and by the derivative at b*; the scores have mean zero (not so for the direct
    policy's free coordinates, whose mean Σ_a e_sa moves the estimator's mean with b)."""
    mdp, policy, theta, p, batch, _ = _enumerated(kind, absorbing)
    returns = discounted_return(batch.rewards, mdp.gamma)
    scores = gradients.trajectory_scores(batch, policy, theta)
    b_star = gradients.optimal_constant_baseline(returns, scores, p)
    grid = np.linspace(b_star - 3, b_star + 3, 601)
    variances = np.array([_total_variance(p, returns, scores, b) for b in grid])
    assert abs(grid[np.argmin(variances)] - b_star) <= 0.005
    h = 1e-4
    up, down = (_total_variance(p, returns, scores, b_star + sign * h) for sign in (1, -1))
    slope = (up - down) / (2 * h)
    assert abs(slope) < 1e-8
    assert _total_variance(p, returns, scores, 0.0) > _total_variance(p, returns, scores, b_star)


@pytest.mark.parametrize("absorbing", MDPS.values(), ids=MDPS.keys())
def test_undiscounted_constant_baseline_keeps_the_estimator_unbiased(kind, absorbing):
    """E[(R − b) Σ_t ψ_t] over every trajectory equals the exact gradient, and equals (R − b) ψ per trajectory."""
    mdp, policy, theta, p, batch, _ = _enumerated(kind, absorbing)
    b = 1.7

    def estimator(tr):
        return reinforce_gradient(tr, policy, theta, mdp.gamma, baseline=b, discount_baseline=False)

    mean = expectation(p, batch, estimator)
    exact = exact_policy_gradient(mdp, policy, theta, H)
    np.testing.assert_allclose(_tangent(kind, mean), _tangent(kind, exact), atol=1e-12, rtol=0)
    returns = discounted_return(batch.rewards, mdp.gamma)
    by_hand = np.tensordot(returns - b, gradients.trajectory_scores(batch, policy, theta), axes=1) / batch.n
    np.testing.assert_allclose(estimator(batch), by_hand, atol=1e-12, rtol=0)


@pytest.mark.parametrize("th", [0.1, 0.3, 0.5, 0.85])
def test_optimal_constant_baseline_of_the_two_action_example_is_the_closed_form(th):
    """b* = (1 − θ) R(a₁) + θ R(a₂), the minimizer that Chapter 5 derives with SymPy."""
    R1, R2 = 2.0, -1.0
    mdp = FiniteMDP(np.ones((1, 2, 1)), r=[[R1, R2]], rho=[1.0], gamma=0.9)
    policy, theta = DirectPolicy(1, 2), np.array([[th, 1 - th]])
    states, actions = all_trajectories(1, 2, 0)
    p = fact1(mdp, theta, states, actions)
    batch = as_batch(mdp, states, actions)
    b_star = gradients.optimal_constant_baseline(
        discounted_return(batch.rewards, 0.9), gradients.trajectory_scores(batch, policy, theta), p
    )
    assert b_star == pytest.approx((1 - th) * R1 + th * R2, rel=1e-12)


def test_optimal_constant_baseline_sample_form_and_bad_input():
    returns = np.array([1.0, 0.0, 3.0])
    scores = np.array([[1.0, 0.0], [2.0, 2.0], [0.0, -1.0]])
    assert gradients.optimal_constant_baseline(returns, scores) == pytest.approx((1 * 1 + 0 * 8 + 3 * 1) / 10)
    with pytest.raises(ValueError, match="returns must have shape"):
        gradients.optimal_constant_baseline(np.ones((3, 1)), scores)
    with pytest.raises(ValueError, match="scores must have shape"):
        gradients.optimal_constant_baseline(returns, scores[:2])
    with pytest.raises(ValueError, match="probabilities must be >= 0"):
        gradients.optimal_constant_baseline(returns, scores, [0.5, 0.6, -0.1])
    with pytest.raises(ValueError, match="every score is zero"):
        gradients.optimal_constant_baseline(returns, np.zeros((3, 2)))
    batch = Trajectories(np.zeros((2, 2), int), np.zeros((2, 1), int), np.ones((2, 1)), np.ones((2, 1), bool))
    with pytest.raises(ValueError, match="discount_baseline=False needs a number"):
        reinforce_gradient(
            batch, SoftmaxPolicy(1, 2), np.zeros((1, 2)), 0.9, baseline=np.ones(1), discount_baseline=False
        )
    with pytest.raises(TypeError, match="discount_baseline must be a bool"):
        reinforce_gradient(batch, SoftmaxPolicy(1, 2), np.zeros((1, 2)), 0.9, baseline=1.0, discount_baseline=1)
    with pytest.raises(TypeError, match="trajectories must be"):
        gradients.trajectory_scores("batch", SoftmaxPolicy(1, 2), np.zeros((1, 2)))


@settings(max_examples=40, deadline=None)
@given(
    st.integers(1, 4),
    st.integers(1, 3),
    st.sampled_from([0, 1, 4, 15, None]),
    st.floats(0.05, 0.99),
    st.integers(0, 2**32 - 1),
    st.sampled_from(["softmax", "neural", "direct"]),
)
def test_exact_gradient_is_the_formula_of_its_docstring_from_the_public_functions_bit_for_bit(
    n_s, n_a, horizon, gamma, seed, family
):
    """The policy table and kernel computed once give the very numbers of the formula composed of
    :func:`state_distributions`, :func:`policy_values` (or the discounted visits and values) and the
    weighted gradient of the probabilities through the scores."""
    from lib.mdp import discounted_values, discounted_visits, policy_values, state_distributions
    from lib.policies import _grad_prob_by_scores

    rng, mdp, policy, theta = _random_problem(n_s, n_a, gamma, seed, family)
    if horizon is None:
        M = discounted_visits(mdp, policy, theta)[:, None] * discounted_values(mdp, policy, theta)[1]
    else:
        d = state_distributions(mdp, policy, theta, horizon)
        Q = policy_values(mdp, policy, theta, horizon)[1]
        M = np.einsum("t,ts,tsa->sa", mdp.gamma ** np.arange(horizon + 1), d, Q)
    by_parts = _grad_prob_by_scores(policy, theta, M) if family == "softmax" else policy.weighted_grad_prob(theta, M)
    np.testing.assert_array_equal(exact_policy_gradient(mdp, policy, theta, horizon), by_parts)
