"""Tests of :mod:`lib.policies`: every score against finite differences of log π.

For each policy class the analytic :math:`\\nabla_\\theta \\log \\pi_\\theta(a \\mid s)`
(and the weighted sum :math:`\\sum_j w_j \\nabla_\\theta \\log \\pi_\\theta(a_j \\mid s_j)`)
is compared with central differences of ``log_prob``, coordinate by coordinate.
The direct policy lives on the simplex, so there the comparison is along directions
tangent to it (rows summing to zero) and the full score against its closed form.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from _enumerate import central_gradient, directional_derivative
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from lib import DirectPolicy, GaussianPolicy, NeuralSoftmaxPolicy, SoftmaxPolicy
from lib.policies import Policy, TabularPolicy, log_softmax, softmax

S, A = 3, 4


def _discrete_batch(rng, n_states, n_actions, m=7):
    return rng.integers(n_states, size=m), rng.integers(n_actions, size=m), rng.standard_normal(m)


def _check_scores_by_finite_differences(policy, theta, states, actions, weights, atol):
    scores = policy.grad_log_prob(theta, states, actions)
    assert scores.shape == (len(states), *policy.shape)
    for j in range(len(states)):
        fd = central_gradient(lambda th, j=j: policy.log_prob(th, states[j : j + 1], actions[j : j + 1])[0], theta)
        np.testing.assert_allclose(scores[j], fd, atol=atol, rtol=0)
    weighted = policy.weighted_grad_log_prob(theta, states, actions, weights)
    assert weighted.shape == policy.shape
    fd = central_gradient(lambda th: weights @ policy.log_prob(th, states, actions), theta)
    np.testing.assert_allclose(weighted, fd, atol=atol * len(states), rtol=0)


# --- scores against finite differences ------------------------------------------------


def test_softmax_scores_equal_finite_differences():
    rng = np.random.default_rng(0)
    policy = SoftmaxPolicy(S, A)
    states, actions, weights = _discrete_batch(rng, S, A)
    _check_scores_by_finite_differences(policy, rng.standard_normal((S, A)), states, actions, weights, 1e-8)


@pytest.mark.parametrize("features", ["one-hot", "coordinates"])
def test_neural_softmax_backpropagation_equals_finite_differences(features):
    rng = np.random.default_rng(1)
    x = np.eye(S) if features == "one-hot" else rng.standard_normal((S, 2))
    policy = NeuralSoftmaxPolicy(x, A, hidden=5)
    theta = rng.standard_normal(policy.shape)
    states, actions, weights = _discrete_batch(rng, S, A)
    _check_scores_by_finite_differences(policy, theta, states, actions, weights, 1e-8)


def test_neural_softmax_parameter_layout_and_logits():
    rng = np.random.default_rng(2)
    x = rng.standard_normal((S, 2))
    policy = NeuralSoftmaxPolicy(x, A, hidden=5)
    assert policy.shape == (5 * 2 + 5 + A * 5 + A,)
    theta = rng.standard_normal(policy.shape)
    W1, b1, W2, b2 = policy.unpack(theta)
    assert W1.shape == (5, 2) and b1.shape == (5,) and W2.shape == (A, 5) and b2.shape == (A,)
    by_hand = np.array([W2 @ np.tanh(W1 @ x[s] + b1) + b2 for s in range(S)])
    np.testing.assert_allclose(policy.logits(theta), by_hand, rtol=1e-13)
    np.testing.assert_allclose(policy.probs(theta), np.exp(by_hand) / np.exp(by_hand).sum(1, keepdims=True),
                               rtol=1e-12)


@pytest.mark.parametrize("state_dependent_std", [False, True], ids=["fixed-std", "state-std"])
@pytest.mark.parametrize(("state_dim", "action_dim"), [(2, 1), (3, 2)])
def test_gaussian_scores_equal_finite_differences(state_dim, action_dim, state_dependent_std):
    rng = np.random.default_rng(3)
    policy = GaussianPolicy(state_dim, action_dim, state_dependent_std)
    theta = 0.5 * rng.standard_normal(policy.shape)
    states = rng.standard_normal((6, state_dim))
    actions = rng.standard_normal((6, action_dim))
    scale = np.abs(policy.grad_log_prob(theta, states, actions)).max()
    _check_scores_by_finite_differences(policy, theta, states, actions, rng.standard_normal(6), 1e-9 * max(scale, 100))


def test_gaussian_log_prob_is_the_normal_density():
    policy = GaussianPolicy(2, 2)
    W, b, ell = np.array([[1.0, -2.0], [0.5, 0.0]]), np.array([0.1, -0.3]), np.array([0.2, -1.0])
    theta = policy.pack(W, b, ell)
    s, a = np.array([[0.3, 0.7]]), np.array([[-1.0, 0.4]])
    mu = W @ s[0] + b
    sd = np.exp(ell)
    density = math.prod(
        math.exp(-0.5 * ((a[0, i] - mu[i]) / sd[i]) ** 2) / (sd[i] * math.sqrt(2 * math.pi)) for i in range(2)
    )
    assert policy.log_prob(theta, s, a)[0] == pytest.approx(math.log(density), rel=1e-13)
    np.testing.assert_allclose(policy.mean(theta, s), mu[None], rtol=1e-14)
    W2, b2, ell2 = policy.unpack(theta)
    np.testing.assert_array_equal(W2, W)
    np.testing.assert_array_equal(b2, b)
    np.testing.assert_array_equal(ell2, ell)


def test_state_dependent_gaussian_log_prob_is_the_normal_density_with_std_exp_c_plus_Ls():
    policy = GaussianPolicy(2, 2, state_dependent_std=True)
    W, b = np.array([[1.0, -2.0], [0.5, 0.0]]), np.array([0.1, -0.3])
    c, L = np.array([0.2, -1.0]), np.array([[0.5, 0.0], [-1.0, 2.0]])
    theta = policy.pack(W, b, c, L)
    assert theta.shape == policy.shape == (12,)
    s, a = np.array([[0.3, 0.7]]), np.array([[-1.0, 0.4]])
    mu, sd = W @ s[0] + b, np.exp(c + L @ s[0])
    density = math.prod(
        math.exp(-0.5 * ((a[0, i] - mu[i]) / sd[i]) ** 2) / (sd[i] * math.sqrt(2 * math.pi)) for i in range(2)
    )
    assert policy.log_prob(theta, s, a)[0] == pytest.approx(math.log(density), rel=1e-13)
    np.testing.assert_allclose(policy.std(theta, s), sd[None], rtol=1e-14)
    for part, expected in zip(policy.unpack(theta), (W, b, c, L), strict=True):
        np.testing.assert_array_equal(part, expected)


def test_state_dependent_gaussian_with_zero_gain_is_the_fixed_spread_policy():
    """With L = 0 the two parameterizations give the same density, scores (first blocks) and draws."""
    rng = np.random.default_rng(7)
    fixed, varying = GaussianPolicy(3, 2), GaussianPolicy(3, 2, state_dependent_std=True)
    theta = 0.5 * rng.standard_normal(fixed.shape)
    theta_v = np.concatenate([theta, np.zeros(6)])
    states, actions = rng.standard_normal((5, 3)), rng.standard_normal((5, 2))
    np.testing.assert_array_equal(varying.log_prob(theta_v, states, actions), fixed.log_prob(theta, states, actions))
    np.testing.assert_array_equal(varying.grad_log_prob(theta_v, states, actions)[:, : fixed.shape[0]],
                                  fixed.grad_log_prob(theta, states, actions))
    np.testing.assert_array_equal(varying.std(theta_v, states), fixed.std(theta, states))
    np.testing.assert_array_equal(varying.sample(theta_v, states, np.random.default_rng(1)),
                                  fixed.sample(theta, states, np.random.default_rng(1)))


def test_direct_scores_along_tangent_directions_equal_finite_differences():
    rng = np.random.default_rng(4)
    policy = DirectPolicy(S, A)
    theta = policy.init(rng)
    states, actions, weights = _discrete_batch(rng, S, A)
    scores = policy.grad_log_prob(theta, states, actions)
    weighted = policy.weighted_grad_log_prob(theta, states, actions, weights)
    for _ in range(5):
        d = rng.standard_normal((S, A))
        d -= d.mean(axis=1, keepdims=True)
        for j in range(len(states)):
            fd = directional_derivative(lambda th, j=j: policy.log_prob(th, states[j : j + 1], actions[j : j + 1])[0],
                                        theta, d, h=1e-6)
            assert np.sum(scores[j] * d) == pytest.approx(fd, abs=1e-6)
        fd = directional_derivative(lambda th: weights @ policy.log_prob(th, states, actions), theta, d, h=1e-6)
        assert np.sum(weighted * d) == pytest.approx(fd, abs=1e-5)


def test_direct_scores_are_indicator_over_theta():
    theta = np.array([[0.2, 0.8], [0.5, 0.5]])
    policy = DirectPolicy(2, 2)
    scores = policy.grad_log_prob(theta, [0, 1, 0], [1, 0, 0])
    expected = np.zeros((3, 2, 2))
    expected[0, 0, 1] = 1 / 0.8
    expected[1, 1, 0] = 1 / 0.5
    expected[2, 0, 0] = 1 / 0.2
    np.testing.assert_allclose(scores, expected, rtol=1e-15)
    w = np.array([2.0, -1.0, 3.0])
    np.testing.assert_allclose(policy.weighted_grad_log_prob(theta, [0, 1, 0], [1, 0, 0], w),
                               np.tensordot(w, expected, axes=1), rtol=1e-15)
    np.testing.assert_array_equal(policy.weighted_grad_prob(theta, [[1.0, 2.0], [3.0, 4.0]]), [[1, 2], [3, 4]])


def test_softmax_score_rows_sum_to_zero_and_have_mean_zero():
    rng = np.random.default_rng(5)
    policy = SoftmaxPolicy(S, A)
    theta = rng.standard_normal((S, A))
    pi = policy.probs(theta)
    for s in range(S):
        states = np.full(A, s)
        actions = np.arange(A)
        mean = policy.weighted_grad_log_prob(theta, states, actions, pi[s])
        np.testing.assert_allclose(mean, 0.0, atol=1e-15)
        scores = policy.grad_log_prob(theta, states, actions)
        np.testing.assert_allclose(scores.sum(axis=2), 0.0, atol=1e-15)


def test_softmax_is_unchanged_by_a_constant_added_to_a_row():
    policy = SoftmaxPolicy(2, 3)
    theta = np.array([[0.0, math.log(2), math.log(3)], [5.0, 5.0, 5.0]])
    np.testing.assert_allclose(policy.probs(theta), [[1 / 6, 2 / 6, 3 / 6], [1 / 3] * 3], rtol=1e-15)
    np.testing.assert_allclose(policy.probs(theta + [[50.0], [-1000.0]]), policy.probs(theta), rtol=1e-13)


def test_scores_of_an_empty_batch_have_shape_zero_by_theta():
    """A trajectory that starts in an absorbing state has no sampled steps: m = 0."""
    neural = NeuralSoftmaxPolicy(np.eye(S), A, hidden=3)
    gauss = GaussianPolicy(2, 1)
    gauss_state = GaussianPolicy(2, 1, state_dependent_std=True)
    cases = [
        (DirectPolicy(S, A), np.full((S, A), 1 / A), np.zeros(0, int), np.zeros(0, int)),
        (SoftmaxPolicy(S, A), np.zeros((S, A)), np.zeros(0, int), np.zeros(0, int)),
        (neural, np.ones(neural.shape), np.zeros(0, int), np.zeros(0, int)),
        (gauss, np.ones(gauss.shape), np.zeros((0, 2)), np.zeros((0, 1))),
        (gauss_state, np.ones(gauss_state.shape), np.zeros((0, 2)), np.zeros((0, 1))),
    ]
    for policy, theta, states, actions in cases:
        assert policy.grad_log_prob(theta, states, actions).shape == (0, *policy.shape)
        np.testing.assert_array_equal(policy.weighted_grad_log_prob(theta, states, actions, np.zeros(0)),
                                      np.zeros(policy.shape))


# --- numerical care -------------------------------------------------------------------


def test_softmax_with_logits_of_1e3_is_finite():
    policy = SoftmaxPolicy(2, 3)
    theta = np.array([[1e3, -1e3, 0.0], [1e3, 1e3, -1e3]])
    pi = policy.probs(theta)
    assert np.all(np.isfinite(pi))
    np.testing.assert_allclose(pi, [[1.0, 0.0, 0.0], [0.5, 0.5, 0.0]], atol=1e-300)
    logp = policy.log_prob(theta, [0, 0, 1, 1], [0, 1, 1, 2])
    np.testing.assert_allclose(logp, [0.0, -2e3, -math.log(2), -2e3 - math.log(2)], rtol=1e-14)
    scores = policy.grad_log_prob(theta, [0, 1], [1, 0])
    assert np.all(np.isfinite(scores))
    np.testing.assert_allclose(scores[0, 0], [-1.0, 1.0, 0.0], atol=1e-300)
    np.testing.assert_allclose(log_softmax(np.array([1e3, 1e3 + math.log(3)])), [-math.log(4), math.log(3 / 4)],
                               rtol=1e-12)
    np.testing.assert_allclose(softmax(np.array([-1e3, -1e3])), [0.5, 0.5], rtol=1e-15)


def test_neural_softmax_with_huge_outputs_is_finite():
    policy = NeuralSoftmaxPolicy(np.eye(2), 3, hidden=2)
    theta = np.zeros(policy.shape)
    theta[-3:] = [1e3, -1e3, 0.0]
    pi = policy.probs(theta)
    np.testing.assert_allclose(pi, [[1.0, 0.0, 0.0]] * 2, atol=1e-300)
    assert policy.log_prob(theta, [0], [1])[0] == pytest.approx(-2e3, rel=1e-14)
    assert np.all(np.isfinite(policy.grad_log_prob(theta, [0, 1], [1, 2])))


# --- sampling and initialisation ------------------------------------------------------


def test_discrete_sampling_frequencies_match_probabilities():
    """Each state's sampled action counts pass Pearson's test at level 0.001 (χ²(3) critical value 16.266)."""
    rng = np.random.default_rng(6)
    policy = SoftmaxPolicy(S, A)
    theta = rng.standard_normal((S, A))
    n = 20_000
    pi = policy.probs(theta)
    for s in range(S):
        a = policy.sample(theta, np.full(n, s), np.random.default_rng(s))
        counts = np.bincount(a, minlength=A)
        x2 = np.sum((counts - n * pi[s]) ** 2 / (n * pi[s]))
        assert x2 < 16.266


def test_direct_and_neural_sampling_respect_zero_probabilities():
    theta = np.array([[0.0, 1.0, 0.0], [0.5, 0.0, 0.5]])
    a = DirectPolicy(2, 3).sample(theta, np.array([0] * 500 + [1] * 500), np.random.default_rng(7))
    assert np.all(a[:500] == 1) and set(a[500:]) == {0, 2}
    neural = NeuralSoftmaxPolicy(np.eye(2), 2, hidden=3)
    a = neural.sample(neural.init(np.random.default_rng(8)), np.zeros(4000, int), np.random.default_rng(9))
    assert abs(a.mean() - 0.5) < 4 * 0.5 / math.sqrt(4000)


def test_gaussian_samples_have_the_policy_mean_and_standard_deviation():
    policy = GaussianPolicy(2, 2)
    theta = policy.pack([[1.0, 0.0], [0.0, -1.0]], [0.5, 0.0], [math.log(0.3), math.log(2.0)])
    n = 40_000
    states = np.tile([[1.0, 2.0]], (n, 1))
    a = policy.sample(theta, states, np.random.default_rng(10))
    assert a.shape == (n, 2)
    se = np.array([0.3, 2.0]) / math.sqrt(n)
    assert np.all(np.abs(a.mean(axis=0) - [1.5, -2.0]) < 4 * se)
    np.testing.assert_allclose(a.std(axis=0), [0.3, 2.0], rtol=0.02)


def test_state_dependent_gaussian_samples_spread_as_exp_c_plus_Ls_in_each_state():
    policy = GaussianPolicy(2, 1, state_dependent_std=True)
    theta = policy.pack([[1.0, 0.0]], [0.5], [math.log(0.3)], [[1.0, -0.5]])
    n = 40_000
    for state in ([0.0, 0.0], [1.0, 0.0], [0.0, 2.0]):
        a = policy.sample(theta, np.tile([state], (n, 1)), np.random.default_rng(10))[:, 0]
        sd = 0.3 * math.exp(state[0] - 0.5 * state[1])
        assert abs(a.mean() - (state[0] + 0.5)) < 4 * sd / math.sqrt(n)
        assert a.std() == pytest.approx(sd, rel=0.02)


@pytest.mark.parametrize("state_dependent_std", [False, True], ids=["fixed-std", "state-std"])
def test_gaussian_sampler_draws_exactly_what_sample_draws(state_dependent_std):
    policy = GaussianPolicy(2, 2, state_dependent_std)
    theta = 0.5 * np.random.default_rng(3).standard_normal(policy.shape)
    states = np.random.default_rng(1).standard_normal((6, 2))
    draw = policy.sampler(theta, states)
    rng_fast, rng_public = np.random.default_rng(2), np.random.default_rng(2)
    for k in range(3):
        np.testing.assert_array_equal(draw(states + k, rng_fast), policy.sample(theta, states + k, rng_public))


def test_gaussian_sampler_checks_theta_and_the_first_states():
    policy = GaussianPolicy(2, 1)
    theta = policy.init(np.random.default_rng(0))
    with pytest.raises(ValueError, match="theta must have shape"):
        policy.sampler(np.zeros(3), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="theta must be finite"):
        policy.sampler(np.full(4, np.nan), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="states must have shape"):
        policy.sampler(theta, np.zeros((4, 3)))
    with pytest.raises(ValueError, match="states must be finite"):
        policy.sampler(theta, [[0.0, np.inf]])


def _discrete_policies(rng):
    neural = NeuralSoftmaxPolicy(rng.standard_normal((S, 2)), A, hidden=3)
    return [
        (DirectPolicy(S, A), DirectPolicy(S, A).init(rng)),
        (SoftmaxPolicy(S, A), rng.standard_normal((S, A))),
        (neural, rng.standard_normal(neural.shape)),
    ]


def _protocol_members(protocol) -> set[str]:
    return {name for cls in protocol.__mro__ if cls.__name__ in ("Policy", "TabularPolicy")
            for name in vars(cls) if not name.startswith("_")}


def test_every_policy_has_what_the_protocols_list():
    rng = np.random.default_rng(0)
    for policy, _ in _discrete_policies(rng):
        missing = {m for m in _protocol_members(TabularPolicy) if not hasattr(policy, m)}
        assert not missing, f"{type(policy).__name__} lacks {missing}"
    gauss = GaussianPolicy(2, 1)
    assert not {m for m in _protocol_members(Policy) if not hasattr(gauss, m)}
    assert _protocol_members(Policy) >= {"shape", "init", "log_prob", "grad_log_prob", "weighted_grad_log_prob",
                                         "sample", "sampler", "project"}


def test_discrete_samplers_draw_exactly_what_sample_draws():
    rng = np.random.default_rng(4)
    states = np.array([0, 2, 1, 1, 0, 2])
    for policy, theta in _discrete_policies(rng):
        draw = policy.sampler(theta, states)
        rng_fast, rng_public = np.random.default_rng(2), np.random.default_rng(2)
        for k in range(3):
            s = np.roll(states, k)
            np.testing.assert_array_equal(draw(s, rng_fast), policy.sample(theta, s, rng_public))
        with pytest.raises(ValueError, match="states must hold indices"):
            policy.sampler(theta, [S])


def test_weighted_grad_prob_is_the_directional_derivative_of_the_weighted_table():
    """d/dε Σ w_{s,a} π_{θ + ε d}(a | s) at ε = 0 equals <Σ w ∇π, d>, by central differences."""
    rng = np.random.default_rng(5)
    for policy, theta in _discrete_policies(rng)[1:]:
        w = rng.standard_normal((S, A))
        d = rng.standard_normal(policy.shape)
        fd = directional_derivative(lambda th, w=w, policy=policy: np.sum(w * policy.probs(th)), theta, d)
        assert np.sum(policy.weighted_grad_prob(theta, w) * d) == pytest.approx(fd, rel=1e-7, abs=1e-9)


def test_project_is_the_identity_for_unconstrained_policies():
    rng = np.random.default_rng(6)
    for policy, theta in _discrete_policies(rng)[1:] + [(GaussianPolicy(2, 1), rng.standard_normal(4))]:
        np.testing.assert_array_equal(policy.project(theta), theta)
        with pytest.raises(ValueError, match="theta must have shape"):
            policy.project(np.zeros(7))


def test_initial_parameters():
    rng = np.random.default_rng(11)
    theta = DirectPolicy(S, A).init(rng)
    assert theta.shape == (S, A) and np.all(theta >= 0)
    np.testing.assert_allclose(theta.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_array_equal(SoftmaxPolicy(S, A).init(rng), np.zeros((S, A)))
    assert np.std(SoftmaxPolicy(S, A).init(rng, scale=2.0)) > 0
    neural = NeuralSoftmaxPolicy(np.eye(S), A, hidden=4)
    np.testing.assert_allclose(neural.probs(neural.init(rng)), 1.0 / A, rtol=1e-14)
    gauss = GaussianPolicy(3, 2)
    np.testing.assert_array_equal(gauss.unpack(gauss.init(rng, log_std=-1.0))[2], [-1.0, -1.0])
    varying = GaussianPolicy(3, 2, state_dependent_std=True)
    *_, c, L = varying.unpack(varying.init(rng, log_std=-1.0))
    np.testing.assert_array_equal(c, [-1.0, -1.0])
    np.testing.assert_array_equal(L, np.zeros((2, 3)))


# --- the projection onto the simplex --------------------------------------------------


def _check_is_projection(v: np.ndarray, x: np.ndarray) -> None:
    """KKT conditions of min ‖x − v‖² on the simplex: x = max(v − τ, 0) for one τ per row."""
    assert np.all(x >= 0)
    np.testing.assert_allclose(x.sum(axis=1), 1.0, atol=1e-12)
    for vi, xi in zip(v, x, strict=True):
        support = xi > 0
        tau = vi[support] - xi[support]
        np.testing.assert_allclose(tau, tau[0], atol=1e-12)
        assert np.all(vi[~support] <= tau[0] + 1e-12)


def test_project_satisfies_the_kkt_conditions_and_beats_every_other_point():
    rng = np.random.default_rng(12)
    policy = DirectPolicy(5, 4)
    v = 2.0 * rng.standard_normal((5, 4))
    x = policy.project(v)
    _check_is_projection(v, x)
    others = rng.dirichlet(np.ones(4), size=(2000, 5))
    others[:4, 0] = np.eye(4)
    best = np.linalg.norm(v - x, axis=1)
    assert np.all(np.linalg.norm(v[None] - others, axis=2) >= best[None] - 1e-12)


def test_project_of_hand_computed_points():
    policy = DirectPolicy(4, 3)
    v = np.array([[0.5, 0.5, 0.5], [2.0, 0.0, 0.0], [0.2, 0.3, 0.5], [1.0, 1.0, -5.0]])
    np.testing.assert_allclose(policy.project(v), [[1 / 3] * 3, [1.0, 0.0, 0.0], [0.2, 0.3, 0.5], [0.5, 0.5, 0.0]],
                               atol=1e-15)


@settings(max_examples=50, deadline=None)
@given(hnp.arrays(np.float64, (3, 4), elements=st.floats(-1e3, 1e3, allow_nan=False)))
def test_project_always_lands_on_the_simplex_at_the_nearest_point(v):
    x = DirectPolicy(3, 4).project(v)
    _check_is_projection(v, x)
    np.testing.assert_allclose(DirectPolicy(3, 4).project(x), x, atol=1e-12)


@settings(max_examples=50, deadline=None)
@given(hnp.arrays(np.float64, (2, 3), elements=st.floats(-1e4, 1e4, allow_nan=False)))
def test_softmax_probabilities_are_finite_for_any_finite_logits(theta):
    pi = SoftmaxPolicy(2, 3).probs(theta)
    assert np.all(np.isfinite(pi)) and np.all(pi >= 0)
    np.testing.assert_allclose(pi.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(np.isfinite(SoftmaxPolicy(2, 3).grad_log_prob(theta, [0, 1], [2, 0])))


@settings(max_examples=50, deadline=None)
@given(
    st.sampled_from(["direct", "softmax", "neural"]),
    st.lists(st.integers(1, 5), min_size=1, max_size=3),
    st.sampled_from(["shape", "nan", "inf"]),
)
def test_invalid_theta_always_raises(family, shape, fault):
    policy = {"direct": DirectPolicy(3, 2), "softmax": SoftmaxPolicy(3, 2),
              "neural": NeuralSoftmaxPolicy(np.eye(3), 2, hidden=2)}[family]
    if fault == "shape":
        if tuple(shape) == policy.shape:
            shape = [*shape, 1]
        theta = np.full(shape, 0.5)
    else:
        theta = np.full(policy.shape, 0.5)
        theta.flat[len(shape) % theta.size] = np.nan if fault == "nan" else np.inf
    with pytest.raises(ValueError, match="theta"):
        policy.probs(theta)
    with pytest.raises(ValueError, match="theta"):
        policy.weighted_grad_log_prob(theta, [0, 1], [1, 0], [1.0, 2.0])


# --- bad input ------------------------------------------------------------------------

ALL = [
    (DirectPolicy(S, A), np.full((S, A), 1.0 / A)),
    (SoftmaxPolicy(S, A), np.zeros((S, A))),
    (NeuralSoftmaxPolicy(np.eye(S), A, hidden=2), np.zeros(NeuralSoftmaxPolicy(np.eye(S), A, hidden=2).shape)),
]


@pytest.mark.parametrize(("policy", "theta"), ALL, ids=["direct", "softmax", "neural"])
def test_discrete_policies_reject_bad_theta_states_actions_and_weights(policy, theta):
    s, a = np.array([0, 1]), np.array([1, 2])
    with pytest.raises(ValueError, match="theta must have shape"):
        policy.log_prob(np.append(theta, 0.0), s, a)
    with pytest.raises(ValueError, match="theta must be finite"):
        policy.probs(np.full_like(theta, np.nan))
    with pytest.raises(ValueError, match="actions must hold indices in 0 … 3"):
        policy.log_prob(theta, s, np.array([0, A]))
    with pytest.raises(ValueError, match="actions must hold indices"):
        policy.grad_log_prob(theta, s, np.array([-1, 0]))
    with pytest.raises(ValueError, match="states must hold indices in 0 … 2"):
        policy.weighted_grad_log_prob(theta, np.array([0, S]), a, [1.0, 1.0])
    with pytest.raises(ValueError, match="states must be a 1-d integer array"):
        policy.log_prob(theta, s.astype(float), a)
    with pytest.raises(ValueError, match="same length"):
        policy.log_prob(theta, s, a[:1])
    with pytest.raises(ValueError, match="weights must have shape"):
        policy.weighted_grad_log_prob(theta, s, a, [1.0])
    with pytest.raises(ValueError, match="weights must be finite"):
        policy.weighted_grad_log_prob(theta, s, a, [1.0, np.inf])
    with pytest.raises(TypeError, match="rng"):
        policy.sample(theta, s, rng=1)


def test_direct_policy_rejects_theta_off_the_simplex_and_zero_probability_scores():
    policy = DirectPolicy(2, 2)
    with pytest.raises(ValueError, match="theta of a DirectPolicy must be >= 0"):
        policy.probs([[1.2, -0.2], [0.5, 0.5]])
    with pytest.raises(ValueError, match="theta of a DirectPolicy"):
        policy.probs([[0.5, 0.5 + 1e-6], [0.5, 0.5]])
    with pytest.raises(ValueError, match="probability 0"):
        policy.weighted_grad_log_prob([[1.0, 0.0], [0.5, 0.5]], [0], [1], [1.0])
    with pytest.raises(ValueError, match="probability 0"):
        policy.grad_log_prob([[1.0, 0.0], [0.5, 0.5]], [0], [1])


def test_gaussian_policy_rejects_bad_shapes():
    policy = GaussianPolicy(2, 1)
    theta = policy.init(np.random.default_rng(0))
    with pytest.raises(ValueError, match="states must have shape"):
        policy.log_prob(theta, np.zeros((3, 3)), np.zeros((3, 1)))
    with pytest.raises(ValueError, match="actions must have shape"):
        policy.log_prob(theta, np.zeros((3, 2)), np.zeros((2, 1)))
    with pytest.raises(ValueError, match="theta must have shape"):
        policy.mean(np.zeros(3), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="actions must be finite"):
        policy.log_prob(theta, np.zeros((1, 2)), [[np.nan]])
    with pytest.raises(ValueError, match="W must have shape"):
        policy.pack(np.zeros((2, 2)), [0.0], [0.0])
    with pytest.raises(ValueError, match="only a parameter of a GaussianPolicy with state_dependent_std=True"):
        policy.pack(np.zeros((1, 2)), [0.0], [0.0], log_std_gain=np.zeros((1, 2)))
    varying = GaussianPolicy(2, 1, state_dependent_std=True)
    with pytest.raises(ValueError, match="log_std_gain, the gain L of shape"):
        varying.pack(np.zeros((1, 2)), [0.0], [0.0])
    with pytest.raises(ValueError, match="log_std_gain must have shape"):
        varying.pack(np.zeros((1, 2)), [0.0], [0.0], log_std_gain=np.zeros((2, 1)))
    with pytest.raises(TypeError, match="state_dependent_std must be True or False"):
        GaussianPolicy(2, 1, state_dependent_std=1)


def test_gaussian_sample_rejects_bad_theta_states_and_rng():
    policy = GaussianPolicy(2, 1)
    theta = policy.init(np.random.default_rng(0))
    with pytest.raises(ValueError, match="theta must have shape"):
        policy.sample(np.zeros(5), np.zeros((4, 2)), np.random.default_rng(0))
    with pytest.raises(ValueError, match="states must have shape"):
        policy.sample(theta, np.zeros(2), np.random.default_rng(0))
    with pytest.raises(ValueError, match="states must be finite"):
        policy.sample(theta, [[np.nan, 0.0]], np.random.default_rng(0))
    with pytest.raises(TypeError, match="rng must be a numpy.random.Generator"):
        policy.sample(theta, np.zeros((4, 2)), 0)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: DirectPolicy(0, 2), "n_states"),
        (lambda: SoftmaxPolicy(2, 0), "n_actions"),
        (lambda: NeuralSoftmaxPolicy(np.eye(2), 2, hidden=0), "hidden"),
        (lambda: NeuralSoftmaxPolicy(np.ones(3), 2), "features must have shape"),
        (lambda: GaussianPolicy(0), "state_dim"),
    ],
)
def test_policy_constructors_reject_bad_sizes(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_policy_constructors_reject_non_integer_sizes():
    with pytest.raises(TypeError, match="n_states"):
        SoftmaxPolicy(2.0, 2)
    with pytest.raises(TypeError, match="action_dim"):
        GaussianPolicy(2, 1.5)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 5), st.integers(1, 4), st.floats(0.0, 800.0), st.integers(0, 2**32 - 1))
def test_softmax_weighted_grad_prob_is_the_weighted_score_sum_over_the_pairs_bit_for_bit(n_s, n_a, scale, seed):
    """The table formula gives the very numbers of the sum of the scores over every pair of positive probability
    (logits up to 800 apart, so that probabilities underflow to 0, and weights of both signs)."""
    from lib.policies import _grad_prob_by_scores

    rng = np.random.default_rng(seed)
    policy = SoftmaxPolicy(n_s, n_a)
    theta = scale * rng.standard_normal((n_s, n_a))
    weights = rng.standard_normal((n_s, n_a)) * 10.0 ** rng.integers(-3, 4, size=(n_s, n_a))
    fast = policy.weighted_grad_prob(theta, weights)
    by_scores = _grad_prob_by_scores(policy, theta, weights)
    np.testing.assert_array_equal(fast, by_scores)
    assert np.array_equal(np.signbit(fast), np.signbit(by_scores))
    with pytest.raises(ValueError, match="weights must have shape"):
        policy.weighted_grad_prob(theta, np.zeros(n_s * n_a + 1))
