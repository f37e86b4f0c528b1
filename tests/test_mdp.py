"""Tests of :mod:`lib.mdp` against exact answers.

On MDPs small enough to list every trajectory τ_H = (s_0, a_0, …, s_H, a_H, s_{H+1})
(S = 3 states, A = 2 actions, H = 2: 3⁴ · 2³ = 648 of them) Fact 1 is evaluated by an
explicit loop, so the probabilities, the returns and the state marginals have exact
values to compare with; the sampler is checked against them by a chi-square test.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from _enumerate import (
    all_trajectories,
    as_batch,
    chi2_critical,
    chi2_statistic,
    discounted,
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
    discounted_values,
    discounted_visits,
    expected_return,
    gridworld,
    policy_values,
    reinforce_gradient,
    sample_trajectories,
    state_distributions,
    trajectory_probability,
)

S, A, H = 3, 2, 2


def policies(rng: np.random.Generator):
    """One of each discrete policy class with a random θ."""
    neural = NeuralSoftmaxPolicy(rng.standard_normal((S, 2)), A, hidden=4)
    return [
        (DirectPolicy(S, A), DirectPolicy(S, A).init(rng)),
        (SoftmaxPolicy(S, A), rng.standard_normal((S, A))),
        (neural, rng.standard_normal(neural.shape)),
    ]


POLICY_IDS = ["direct", "softmax", "neural"]


@pytest.fixture(params=range(3), ids=POLICY_IDS)
def policy_theta(request):
    return policies(np.random.default_rng(10))[request.param]


# --- Fact 1 ---------------------------------------------------------------------------


@pytest.mark.parametrize("horizon", [0, 1, 2])
@pytest.mark.parametrize("absorbing", [(), (2,)], ids=["no-absorbing", "absorbing"])
def test_trajectory_probability_is_fact1_and_sums_to_one(policy_theta, horizon, absorbing):
    policy, theta = policy_theta
    mdp = random_mdp(np.random.default_rng(1), S, A, absorbing=absorbing)
    states, actions = all_trajectories(S, A, horizon)
    expected = fact1(mdp, policy.probs(theta), states, actions)
    p = trajectory_probability(mdp, policy, theta, states, actions)
    assert p.shape == (len(states),)
    np.testing.assert_allclose(p, expected, rtol=1e-12, atol=1e-300)
    assert abs(p.sum() - 1.0) < 1e-12
    logp = trajectory_probability(mdp, policy, theta, states, actions, log=True)
    positive = expected > 0
    np.testing.assert_allclose(logp[positive], np.log(expected[positive]), rtol=1e-12)
    assert np.all(logp[~positive] == -np.inf)


def test_trajectory_probability_of_a_hand_computed_trajectory():
    P = np.array([[[0.25, 0.75], [1.0, 0.0]], [[0.5, 0.5], [0.0, 1.0]]])
    mdp = FiniteMDP(P, r=np.zeros((2, 2)), rho=[0.4, 0.6], gamma=1.0)
    theta = np.array([[0.3, 0.7], [0.9, 0.1]])
    # ρ(0) π(1|0) P(0|0,1) π(0|0) P(1|0,0) = 0.4 · 0.7 · 1 · 0.3 · 0.75
    p = trajectory_probability(mdp, DirectPolicy(2, 2), theta, [[0, 0, 1]], [[1, 0]])
    assert p == pytest.approx([0.4 * 0.7 * 1.0 * 0.3 * 0.75], rel=1e-14)


def test_masked_trajectory_probability_is_the_probability_of_the_record():
    """With the mask, p is ρ(s_0) ∏ over the sampled steps: Fact 1 summed over the merged trajectories.

    Only records that can occur are compared (after absorption the state stays); the
    masked factors are left out by definition, so the product does not look at them.
    """
    rng = np.random.default_rng(14)
    mdp = random_mdp(rng, S, A, absorbing=(1,))
    policy, theta = SoftmaxPolicy(S, A), rng.standard_normal((S, A))
    states, actions = all_trajectories(S, A, H)
    batch = as_batch(mdp, states, actions)
    full = fact1(mdp, policy.probs(theta), states, actions)
    keys, n_cells = _keys(batch.states, batch.actions, S, A)
    merged = np.zeros(n_cells)
    np.add.at(merged, keys, full)
    _, first = np.unique(keys, return_index=True)
    first = first[merged[keys[first]] > 0]
    p = trajectory_probability(mdp, policy, theta, batch.states[first], batch.actions[first], mask=batch.mask[first])
    np.testing.assert_allclose(p, merged[keys[first]], rtol=1e-12, atol=1e-300)
    assert p.sum() == pytest.approx(1.0, abs=1e-12)
    assert (~batch.mask[first]).any()
    with pytest.raises(ValueError, match="mask must have the shape"):
        trajectory_probability(mdp, policy, theta, batch.states, batch.actions, mask=batch.mask[:, 1:])


def _keys(states: np.ndarray, actions: np.ndarray, n_states: int, n_actions: int) -> np.ndarray:
    cols = [states[:, j] for j in range(states.shape[1])] + [actions[:, j] for j in range(actions.shape[1])]
    dims = (n_states,) * states.shape[1] + (n_actions,) * actions.shape[1]
    return np.ravel_multi_index([c.astype(np.intp) for c in cols], dims), int(np.prod(dims))


@pytest.mark.parametrize("absorbing", [(), (2,)], ids=["no-absorbing", "absorbing"])
def test_sampled_trajectory_frequencies_fit_fact1_chi_square(absorbing):
    """Pearson's chi-square goodness-of-fit test at significance level 0.001.

    Cells are the trajectories as recorded (after absorption: action 0, masked);
    their probabilities are the Fact 1 probabilities summed over what the record
    merges. Cells with expected count < 5 are pooled. The critical value of χ²(df)
    at level 0.001 comes from the Wilson–Hilferty approximation with z = 3.0902.
    A sample never falls in a cell of probability 0.
    """
    rng = np.random.default_rng(2)
    mdp = random_mdp(rng, S, A, absorbing=absorbing)
    policy, theta = SoftmaxPolicy(S, A), rng.standard_normal((S, A))
    states, actions = all_trajectories(S, A, H)
    batch = as_batch(mdp, states, actions)
    keys, n_cells = _keys(batch.states, batch.actions, S, A)
    prob = np.zeros(n_cells)
    np.add.at(prob, keys, fact1(mdp, policy.probs(theta), states, actions))

    n = 200_000
    sample = sample_trajectories(mdp, policy, theta, H, n, np.random.default_rng(3))
    sample_keys, _ = _keys(sample.states, sample.actions, S, A)
    counts = np.bincount(sample_keys, minlength=n_cells).astype(float)
    assert counts[prob == 0].sum() == 0
    x2, df = chi2_statistic(counts, n * prob)
    assert df > 50
    assert x2 < chi2_critical(df), f"chi-square {x2:.1f} above the 0.001 critical value {chi2_critical(df):.1f}"

    wrong = np.zeros(n_cells)
    np.add.at(wrong, keys, fact1(mdp, SoftmaxPolicy(S, A).probs(theta + [0.2, 0.0]), states, actions))
    x2_wrong, df_wrong = chi2_statistic(counts, n * wrong)
    assert x2_wrong > chi2_critical(df_wrong), "the test must reject a slightly different policy"


def test_chi2_critical_matches_tables():
    # χ²_{0.999} from tables: df = 10 → 29.588, df = 100 → 149.449
    assert chi2_critical(10) == pytest.approx(29.588, rel=1e-2)
    assert chi2_critical(100) == pytest.approx(149.449, rel=1e-3)


def test_sample_trajectories_shapes_dtypes_and_recorded_rewards():
    mdp = random_mdp(np.random.default_rng(4), S, A, absorbing=(0,))
    policy = SoftmaxPolicy(S, A)
    traj = sample_trajectories(mdp, policy, np.zeros((S, A)), 5, 1000, np.random.default_rng(5))
    assert traj.states.shape == (1000, 7) and traj.actions.shape == (1000, 6)
    assert traj.rewards.shape == (1000, 6) and traj.mask.shape == (1000, 6)
    assert traj.n == 1000 and traj.horizon == 5
    assert np.issubdtype(traj.states.dtype, np.unsignedinteger)
    assert np.issubdtype(traj.actions.dtype, np.unsignedinteger)
    assert traj.rewards.dtype == np.float64 and traj.mask.dtype == bool
    s = traj.states[:, :-1].astype(int)
    a = traj.actions.astype(int)
    np.testing.assert_array_equal(traj.mask, s != 0)
    np.testing.assert_array_equal(traj.rewards[traj.mask], mdp.r[s, a][traj.mask])
    assert np.all(traj.rewards[~traj.mask] == 0) and np.all(a[~traj.mask] == 0)
    absorbed = traj.states[:, :-1] == 0
    np.testing.assert_array_equal(traj.states[:, 1:][absorbed], 0)
    assert (~traj.mask).any() and traj.mask.any()


def test_sample_trajectories_is_reproducible_from_the_seed():
    mdp = random_mdp(np.random.default_rng(6))
    theta = np.random.default_rng(7).standard_normal((S, A))
    a = sample_trajectories(mdp, SoftmaxPolicy(S, A), theta, 4, 50, np.random.default_rng(8))
    b = sample_trajectories(mdp, SoftmaxPolicy(S, A), theta, 4, 50, np.random.default_rng(8))
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.actions, b.actions)


def test_sample_never_takes_a_zero_probability_action_or_transition():
    P = np.zeros((3, 2, 3))
    P[:, 0, 0] = 1.0
    P[:, 1, 2] = 1.0
    mdp = FiniteMDP(P, np.ones((3, 2)), rho=[0.0, 1.0, 0.0], gamma=1.0)
    theta = np.array([[1.0, 0.0], [1.0, 0.0], [1.0, 0.0]])
    traj = sample_trajectories(mdp, DirectPolicy(3, 2), theta, 3, 5000, np.random.default_rng(0))
    assert np.all(traj.actions == 0)
    assert np.all(traj.states[:, 0] == 1) and np.all(traj.states[:, 1:] == 0)


class _TopGenerator(np.random.Generator):
    """A generator whose uniform draws are all 1 − 1e-12, the top of [0, 1)."""

    def random(self, size=None, dtype=np.float64, out=None):
        return np.full(size, 1.0 - 1e-12)


def test_sample_never_lands_on_a_trailing_zero_probability_outcome():
    """Rows sum to 1 only within 1e-8: a draw above a row's total must not pick a last outcome of probability 0."""
    P = np.zeros((3, 2, 3))
    P[:, :, 0] = 1.0
    P[0, 1] = [0.5, 0.5 - 5e-9, 0.0]
    rho = [1.0 - 5e-9, 0.0, 0.0]
    mdp = FiniteMDP(P, np.zeros((3, 2)), rho, 0.9)
    theta = np.array([[0.5, 0.5 - 5e-9], [1.0, 0.0], [1.0, 0.0]])
    traj = sample_trajectories(mdp, DirectPolicy(3, 2), theta, 0, 4, _TopGenerator(np.random.PCG64(0)))
    np.testing.assert_array_equal(traj.states, [[0, 1]] * 4)
    np.testing.assert_array_equal(traj.actions, [[1]] * 4)
    assert np.all(trajectory_probability(mdp, DirectPolicy(3, 2), theta, traj.states, traj.actions) > 0)
    a = DirectPolicy(3, 2).sample(theta, np.array([1, 2, 0]), _TopGenerator(np.random.PCG64(0)))
    np.testing.assert_array_equal(a, [0, 0, 1])


# --- exact returns and marginals ------------------------------------------------------


@pytest.mark.parametrize("horizon", [0, 1, 2])
@pytest.mark.parametrize("absorbing", [(), (1,)], ids=["no-absorbing", "absorbing"])
def test_expected_return_is_the_enumerated_mean_discounted_return(policy_theta, horizon, absorbing):
    policy, theta = policy_theta
    mdp = random_mdp(np.random.default_rng(11), S, A, gamma=0.8, absorbing=absorbing)
    states, actions = all_trajectories(S, A, horizon)
    p = fact1(mdp, policy.probs(theta), states, actions)
    returns = np.array([discounted(mdp.r[ss[:-1], aa], mdp.gamma) for ss, aa in zip(states, actions, strict=True)])
    assert expected_return(mdp, policy, theta, horizon) == pytest.approx(p @ returns, rel=1e-12, abs=1e-14)


def test_discounted_values_and_visits_are_the_limits_of_the_finite_horizon_ones(policy_theta):
    """gamma^61 < 1e-18 at gamma = 0.5: H = 60 reaches the infinite-horizon values to rounding."""
    policy, theta = policy_theta
    mdp = random_mdp(np.random.default_rng(8), gamma=0.5, absorbing=(1,))
    V, Q = discounted_values(mdp, policy, theta)
    V_H, Q_H = policy_values(mdp, policy, theta, 60)
    np.testing.assert_allclose(V, V_H[0], atol=1e-14)
    np.testing.assert_allclose(Q, Q_H[0], atol=1e-14)
    visits = discounted_visits(mdp, policy, theta)
    d = state_distributions(mdp, policy, theta, 60)
    np.testing.assert_allclose(visits, 0.5 ** np.arange(61) @ d[:61], atol=1e-14)
    assert visits.sum() == pytest.approx(1 / (1 - 0.5), rel=1e-13)
    assert expected_return(mdp, policy, theta, None) == pytest.approx(mdp.rho @ V, rel=1e-15)


def test_infinite_horizon_objective_of_a_one_state_chain_is_r_over_one_minus_gamma():
    mdp = FiniteMDP(np.ones((1, 2, 1)), [[1.0, 3.0]], [1.0], 0.8)
    theta = np.array([[0.25, 0.75]])
    assert expected_return(mdp, DirectPolicy(1, 2), theta, None) == pytest.approx((0.25 + 2.25) / 0.2, rel=1e-14)


def test_infinite_horizon_needs_gamma_below_one():
    mdp = FiniteMDP(np.ones((1, 1, 1)), [[1.0]], [1.0], 1.0)
    for compute in (discounted_values, discounted_visits):
        with pytest.raises(ValueError, match="needs a discount gamma < 1"):
            compute(mdp, DirectPolicy(1, 1), np.ones((1, 1)))
    with pytest.raises(ValueError, match="give a horizon"):
        expected_return(mdp, DirectPolicy(1, 1), np.ones((1, 1)), None)


def test_expected_return_of_a_one_state_chain_is_a_geometric_sum():
    mdp = FiniteMDP(np.ones((1, 2, 1)), r=[[2.0, -1.0]], rho=[1.0], gamma=0.5)
    theta = np.array([[0.25, 0.75]])
    # each step: 0.25 · 2 + 0.75 · (−1) = −0.25; Σ_{t=0}^{3} 0.5^t = 1.875
    assert expected_return(mdp, DirectPolicy(1, 2), theta, 3) == pytest.approx(-0.25 * 1.875, rel=1e-14)


def test_policy_values_are_enumerated_conditional_returns(policy_theta):
    """V_t(s) = E[Σ_{k=t}^H γ^(k−t) r_k | s_t = s] and Q_t(s, a) likewise given (s_t, a_t), from the enumeration."""
    policy, theta = policy_theta
    mdp = random_mdp(np.random.default_rng(15), S, A, gamma=0.7)
    states, actions = all_trajectories(S, A, H)
    p = fact1(mdp, policy.probs(theta), states, actions)
    V, Q = policy_values(mdp, policy, theta, H)
    assert V.shape == (H + 2, S) and Q.shape == (H + 1, S, A)
    np.testing.assert_array_equal(V[H + 1], 0.0)
    for t in range(H + 1):
        tail = np.array([discounted(mdp.r[ss[t:-1], aa[t:]], mdp.gamma)
                         for ss, aa in zip(states, actions, strict=True)])
        for s in range(S):
            at_s = states[:, t] == s
            assert V[t, s] == pytest.approx((p * tail)[at_s].sum() / p[at_s].sum(), rel=1e-10)
            for a in range(A):
                sel = at_s & (actions[:, t] == a)
                assert Q[t, s, a] == pytest.approx((p * tail)[sel].sum() / p[sel].sum(), rel=1e-10)


@pytest.mark.parametrize("horizon", [0, 2])
def test_state_distributions_are_the_enumerated_marginals(policy_theta, horizon):
    policy, theta = policy_theta
    mdp = random_mdp(np.random.default_rng(12), S, A)
    states, actions = all_trajectories(S, A, horizon)
    p = fact1(mdp, policy.probs(theta), states, actions)
    d = state_distributions(mdp, policy, theta, horizon)
    assert d.shape == (horizon + 1, S)
    for t in range(horizon + 1):
        marginal = np.array([p[states[:, t] == s].sum() for s in range(S)])
        np.testing.assert_allclose(d[t], marginal, rtol=1e-12, atol=1e-15)


# --- FiniteMDP construction -----------------------------------------------------------


def test_finite_mdp_marks_absorbing_zero_reward_states():
    mdp = random_mdp(np.random.default_rng(13), 4, 2, absorbing=(1, 3))
    np.testing.assert_array_equal(mdp.absorbing, [False, True, False, True])
    P = mdp.P.copy()
    r = mdp.r.copy()
    r[1, 0] = 0.5
    np.testing.assert_array_equal(FiniteMDP(P, r, mdp.rho, 0.9).absorbing, [False, False, False, True])


def test_finite_mdp_arrays_are_float64_and_read_only():
    P = np.array([[[1]], [[1]]]).reshape(1, 2, 1)
    mdp = FiniteMDP(P, r=np.array([[1, 2]], dtype=np.int8), rho=[1], gamma=1)
    assert mdp.P.dtype == mdp.r.dtype == mdp.rho.dtype == np.float64
    assert mdp.gamma == 1.0 and mdp.n_states == 1 and mdp.n_actions == 2
    with pytest.raises(ValueError, match="read-only"):
        mdp.P[0, 0, 0] = 0.5


def test_finite_mdp_accepts_rows_within_1e_8():
    P = np.full((2, 1, 2), 0.5)
    P[0, 0, 0] += 5e-9
    FiniteMDP(P, np.zeros((2, 1)), [0.5, 0.5], 0.9)


class _ToyText:
    """A stand-in for a Gymnasium toy-text environment: a table P[s][a] of (prob, s', reward, terminated)."""

    def __init__(self, table, n_states, n_actions, initial=None):
        from gymnasium import spaces

        self.P = table
        self.observation_space = spaces.Discrete(n_states)
        self.action_space = spaces.Discrete(n_actions)
        if initial is not None:
            self.initial_state_distrib = np.asarray(initial)

    @property
    def unwrapped(self):
        return self


def test_from_gymnasium_sums_duplicates_expects_rewards_and_absorbs_terminals():
    table = {
        0: {0: [(0.5, 0, 0, False), (0.25, 0, 0, False), (0.25, 1, 0, False)], 1: [(1.0, 2, 3, True)]},
        1: {0: [(1.0, 0, 1, False)], 1: [(0.5, 1, 2, False), (0.5, 2, 4, True)]},
        2: {0: [(1.0, 2, 0, True)], 1: [(1.0, 2, 0, True)]},
    }
    mdp = FiniteMDP.from_gymnasium(_ToyText(table, 3, 2, initial=[1.0, 0.0, 0.0]), gamma=0.9)
    P = np.zeros((3, 2, 3))
    P[0, 0] = [0.75, 0.25, 0.0]
    P[0, 1] = [0.0, 0.0, 1.0]
    P[1, 0] = [1.0, 0.0, 0.0]
    P[1, 1] = [0.0, 0.5, 0.5]
    P[2, :, 2] = 1.0
    np.testing.assert_allclose(mdp.P, P, atol=1e-15)
    np.testing.assert_allclose(mdp.r, [[0.0, 3.0], [1.0, 0.5 * 2 + 0.5 * 4], [0.0, 0.0]], atol=1e-15)
    assert mdp.r.dtype == np.float64
    np.testing.assert_array_equal(mdp.rho, [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(mdp.absorbing, [False, False, True])
    uniform = FiniteMDP.from_gymnasium(_ToyText(table, 3, 2), gamma=0.9)
    np.testing.assert_allclose(uniform.rho, np.full(3, 1 / 3))


@pytest.mark.parametrize("slippery", [False, True])
def test_from_gymnasium_frozen_lake_rows_absorbing_holes_and_goal(slippery):
    env = gym.make("FrozenLake-v1", is_slippery=slippery)
    mdp = FiniteMDP.from_gymnasium(env, gamma=0.95)
    desc = env.unwrapped.desc.ravel()
    assert mdp.P.shape == (16, 4, 16) and mdp.r.shape == (16, 4)
    np.testing.assert_allclose(mdp.P.sum(axis=2), 1.0, atol=1e-12)
    terminal = (desc == b"H") | (desc == b"G")
    np.testing.assert_array_equal(mdp.absorbing, terminal)
    np.testing.assert_array_equal(mdp.rho, desc == b"S")
    table = env.unwrapped.P
    for s in np.flatnonzero(~terminal):
        for a in range(4):
            want = np.zeros(16)
            reward = 0.0
            for prob, s_next, rew, _ in table[s][a]:
                want[s_next] += prob
                reward += prob * rew
            np.testing.assert_allclose(mdp.P[s, a], want, atol=1e-15)
            assert mdp.r[s, a] == pytest.approx(reward, abs=1e-15)
    goal = int(np.flatnonzero(desc == b"G")[0])
    assert mdp.r[goal - 1, 2] == pytest.approx(1.0 if not slippery else 1 / 3)


def test_from_gymnasium_rejects_an_env_without_a_table():
    class NoTable:
        unwrapped = None

    with pytest.raises(TypeError, match="env"):
        FiniteMDP.from_gymnasium(NoTable(), gamma=0.9)


# --- bad input ------------------------------------------------------------------------


def _valid():
    mdp = random_mdp(np.random.default_rng(20))
    return mdp.P.copy(), mdp.r.copy(), mdp.rho.copy()


def test_finite_mdp_rejects_rows_not_summing_to_one():
    P, r, rho = _valid()
    P[1, 0] *= 1 + 2e-8
    with pytest.raises(ValueError, match="P.*sum to 1"):
        FiniteMDP(P, r, rho, 0.9)


def test_a_row_that_does_not_sum_to_one_is_reported_with_its_own_sum():
    P, r, rho = _valid()
    short = P.copy()
    short[2, 1] *= 0.9 / short[2, 1].sum()
    with pytest.raises(ValueError, match=r"each row P\[s, a, :\] must sum to 1 .*; one sums to 0\.9$"):
        FiniteMDP(short, r, rho, 0.9)
    with pytest.raises(ValueError, match=r"rho must sum to 1 .*; one sums to 1\.25$"):
        FiniteMDP(P, r, rho * 1.25, 0.9)


def test_finite_mdp_rejects_negative_probabilities():
    P, r, rho = _valid()
    P[0, 1, 1] += P[0, 1, 0] + 0.1
    P[0, 1, 0] = -0.1
    assert abs(P[0, 1].sum() - 1) < 1e-12
    with pytest.raises(ValueError, match="P must hold probabilities >= 0"):
        FiniteMDP(P, r, rho, 0.9)


def test_finite_mdp_rejects_a_bad_rho():
    P, r, rho = _valid()
    with pytest.raises(ValueError, match="rho.*sum to 1"):
        FiniteMDP(P, r, rho * 1.01, 0.9)
    with pytest.raises(ValueError, match="rho must hold probabilities >= 0"):
        FiniteMDP(P, r, [1.5, -0.5, 0.0], 0.9)
    with pytest.raises(ValueError, match="rho must have shape"):
        FiniteMDP(P, r, rho[:2] / rho[:2].sum(), 0.9)


@pytest.mark.parametrize(
    ("which", "shape"),
    [("P", (3, 2, 2)), ("P", (3, 2)), ("r", (3, 3)), ("r", (2,)), ("rho", (4,))],
)
def test_finite_mdp_rejects_shapes_that_disagree(which, shape):
    P, r, rho = _valid()
    args = {"P": P, "r": r, "rho": rho}
    args[which] = np.full(shape, 1.0 / shape[-1])
    with pytest.raises(ValueError, match=f"{which} must have shape"):
        FiniteMDP(args["P"], args["r"], args["rho"], 0.9)


@pytest.mark.parametrize("gamma", [0.0, -0.5, 1.0 + 1e-12, 2.0, float("nan"), float("inf")])
def test_finite_mdp_rejects_gamma_outside_zero_one(gamma):
    P, r, rho = _valid()
    with pytest.raises(ValueError, match="gamma"):
        FiniteMDP(P, r, rho, gamma)


@pytest.mark.parametrize("gamma", [True, "0.9", None, [0.9]])
def test_finite_mdp_rejects_a_gamma_that_is_not_a_number(gamma):
    P, r, rho = _valid()
    with pytest.raises(TypeError, match="gamma"):
        FiniteMDP(P, r, rho, gamma)


@pytest.mark.parametrize("which", ["P", "r", "rho"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_finite_mdp_rejects_non_finite_values(which, bad):
    P, r, rho = _valid()
    args = {"P": P, "r": r, "rho": rho}
    args[which].flat[0] = bad
    with pytest.raises(ValueError, match=f"{which} must be finite"):
        FiniteMDP(args["P"], args["r"], args["rho"], 0.9)


def test_sampling_and_returns_reject_bad_horizon_n_rng_and_theta():
    mdp = random_mdp(np.random.default_rng(21))
    pol, theta, rng = SoftmaxPolicy(S, A), np.zeros((S, A)), np.random.default_rng(0)
    with pytest.raises(ValueError, match="horizon"):
        sample_trajectories(mdp, pol, theta, -1, 10, rng)
    with pytest.raises(TypeError, match="horizon"):
        sample_trajectories(mdp, pol, theta, 1.5, 10, rng)
    with pytest.raises(ValueError, match="n must be"):
        sample_trajectories(mdp, pol, theta, 2, 0, rng)
    with pytest.raises(TypeError, match="rng"):
        sample_trajectories(mdp, pol, theta, 2, 10, 0)
    with pytest.raises(ValueError, match="theta must have shape"):
        sample_trajectories(mdp, pol, np.zeros((S, A + 1)), 2, 10, rng)
    with pytest.raises(ValueError, match="theta must be finite"):
        sample_trajectories(mdp, pol, np.full((S, A), np.nan), 2, 10, rng)
    with pytest.raises(ValueError, match="horizon"):
        expected_return(mdp, pol, theta, -1)
    with pytest.raises(ValueError, match="horizon"):
        state_distributions(mdp, pol, theta, -2)
    with pytest.raises(ValueError, match="theta must have shape"):
        expected_return(mdp, pol, np.zeros(S * A), 2)
    with pytest.raises(ValueError, match="policy gives probabilities of shape"):
        expected_return(mdp, SoftmaxPolicy(S + 1, A), np.zeros((S + 1, A)), 2)
    with pytest.raises(ValueError, match="theta of a DirectPolicy"):
        expected_return(mdp, DirectPolicy(S, A), np.full((S, A), 0.6), 2)


def test_trajectory_probability_rejects_bad_states_and_actions():
    mdp = random_mdp(np.random.default_rng(22))
    pol, theta = SoftmaxPolicy(S, A), np.zeros((S, A))
    states, actions = np.zeros((4, 3), int), np.zeros((4, 2), int)
    with pytest.raises(ValueError, match="actions must hold indices in 0 … 1"):
        trajectory_probability(mdp, pol, theta, states, actions + 2)
    with pytest.raises(ValueError, match="actions must hold indices"):
        trajectory_probability(mdp, pol, theta, states, actions - 1)
    with pytest.raises(ValueError, match="states must hold indices in 0 … 2"):
        trajectory_probability(mdp, pol, theta, states + 3, actions)
    with pytest.raises(ValueError, match="states must be an integer array"):
        trajectory_probability(mdp, pol, theta, states.astype(float), actions)
    with pytest.raises(ValueError, match="states must have shape"):
        trajectory_probability(mdp, pol, theta, states[:, :2], actions)


# --- property-based tests -------------------------------------------------------------

unit = st.floats(min_value=0.0, max_value=1.0, allow_nan=False, allow_infinity=False)


@st.composite
def valid_problems(draw):
    n_s = draw(st.integers(1, 4))
    n_a = draw(st.integers(1, 3))
    horizon = draw(st.integers(0, 5))
    gamma = draw(st.floats(min_value=1e-3, max_value=1.0))
    w = np.array(draw(st.lists(unit, min_size=n_s * n_a * n_s, max_size=n_s * n_a * n_s))).reshape(n_s, n_a, n_s)
    w[w.sum(axis=2) == 0] = 1.0
    P = w / w.sum(axis=2, keepdims=True)
    v = np.array(draw(st.lists(unit, min_size=n_s, max_size=n_s)))
    rho = v / v.sum() if v.sum() > 0 else np.full(n_s, 1.0 / n_s)
    reward = st.floats(min_value=-100.0, max_value=100.0, allow_nan=False)
    r = np.array(draw(st.lists(reward, min_size=n_s * n_a, max_size=n_s * n_a))).reshape(n_s, n_a)
    logits = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False)
    theta = np.array(draw(st.lists(logits, min_size=n_s * n_a, max_size=n_s * n_a))).reshape(n_s, n_a)
    return P, r, rho, gamma, theta, horizon


@settings(max_examples=50, deadline=None)
@given(valid_problems(), st.integers(0, 2**32 - 1))
def test_valid_mdps_and_policies_never_raise_and_j_is_within_reward_bounds(problem, seed):
    P, r, rho, gamma, theta, horizon = problem
    mdp = FiniteMDP(P, r, rho, gamma)
    policy = SoftmaxPolicy(*r.shape)
    J = expected_return(mdp, policy, theta, horizon)
    total = sum(gamma**t for t in range(horizon + 1))
    slack = 1e-9 * (1 + np.abs(r).max() * total)
    assert r.min() * total - slack <= J <= r.max() * total + slack
    traj = sample_trajectories(mdp, policy, theta, horizon, 20, np.random.default_rng(seed))
    p = trajectory_probability(mdp, policy, theta, traj.states, traj.actions)
    assert np.all(np.isfinite(p))
    d = state_distributions(mdp, policy, theta, horizon)
    np.testing.assert_allclose(d.sum(axis=1), 1.0, atol=1e-9)


CORRUPTIONS = ["row-sum", "negative", "nan", "inf", "gamma", "shape-r", "shape-rho", "rho-sum"]


@settings(max_examples=50, deadline=None)
@given(valid_problems(), st.sampled_from(CORRUPTIONS), st.integers(0, 2**32 - 1),
       st.floats(min_value=2e-8, max_value=10.0))
def test_invalid_mdps_always_raise(problem, corruption, seed, size):
    P, r, rho, gamma, _, _ = problem
    P, r, rho = P.copy(), r.copy(), rho.copy()
    rng = np.random.default_rng(seed)
    s, a = rng.integers(P.shape[0]), rng.integers(P.shape[1])
    if corruption == "row-sum":
        P[s, a] *= 1 + size
    elif corruption == "negative":
        j = rng.integers(P.shape[2])
        P[s, a, j] = -size
    elif corruption == "nan":
        [P, r, rho][rng.integers(3)].flat[0] = np.nan
    elif corruption == "inf":
        [P, r, rho][rng.integers(3)].flat[0] = -np.inf
    elif corruption == "gamma":
        gamma = float(rng.choice([0.0, -size, 1.0 + size, np.nan]))
    elif corruption == "shape-r":
        r = np.zeros((r.shape[0], r.shape[1] + 1))
    elif corruption == "shape-rho":
        rho = np.full(rho.size + 1, 1.0 / (rho.size + 1))
    else:
        rho = rho * (1 + size)
    with pytest.raises((ValueError, TypeError)):
        FiniteMDP(P, r, rho, gamma)


def test_sampled_rewards_and_mask_are_computed_from_the_table_and_the_lengths():
    mdp = gridworld(0.2, size=3)
    policy = SoftmaxPolicy(9, 4)
    traj = sample_trajectories(mdp, policy, np.zeros((9, 4)), 12, 500, np.random.default_rng(3))
    assert traj.states.dtype == np.uint8 and traj.actions.dtype == np.uint8
    s, a = traj.states[:, :-1].astype(int), traj.actions.astype(int)
    mask = traj.mask
    np.testing.assert_array_equal(traj.rewards, np.where(mask, mdp.r[s, a], 0.0))
    assert traj.rewards.dtype == np.float64
    first_absorbed = np.argmax(np.c_[mdp.absorbing[traj.states[:, 1:]], np.ones(500, bool)], axis=1)
    np.testing.assert_array_equal(mask.sum(axis=1), first_absorbed + 1 - (first_absorbed == 13))
    assert np.all(mask[:, :-1] >= mask[:, 1:]), "a trajectory is never resumed once stopped"


def test_trajectories_check_their_shapes_once_and_name_the_argument():
    states, actions, rewards = np.zeros((2, 3), np.uint8), np.zeros((2, 2), np.uint8), np.zeros((2, 2))
    with pytest.raises(ValueError, match="states must hold H \\+ 2 = 3 states.*from_steps"):
        Trajectories(states[:, :2], actions, rewards)
    with pytest.raises(ValueError, match="rewards must have shape"):
        Trajectories(states, actions, rewards[:, :1])
    with pytest.raises(ValueError, match="mask must be a bool array of shape"):
        Trajectories(states, actions, rewards, np.ones((2, 2)))
    with pytest.raises(ValueError, match="actions must be an integer array"):
        Trajectories(states, actions.astype(float), rewards)
    with pytest.raises(ValueError, match="states must hold indices >= 0"):
        Trajectories(-np.ones((2, 3), int), actions, rewards)
    with pytest.raises(ValueError, match="indices of shapes .* or vectors"):
        Trajectories(np.zeros((2, 3, 1)), actions, rewards)
    with pytest.raises(ValueError, match="rewards must be finite"):
        Trajectories(states, actions, [[0.0, np.nan], [0.0, 0.0]])


def test_trajectories_hold_indices_or_vectors_and_default_to_every_step_taken():
    indexed = Trajectories(np.zeros((2, 3), np.uint8), np.zeros((2, 2), np.uint8), np.array([[1, 2], [3, 4]], np.int8))
    assert indexed.indexed and (indexed.n, indexed.horizon) == (2, 1)
    assert indexed.states.dtype == np.uint8 and indexed.rewards.dtype == np.float64
    assert indexed.mask.dtype == bool and indexed.mask.all()
    vectors = Trajectories(np.zeros((2, 4, 3)), np.zeros((2, 3, 1)), np.zeros((2, 3)))
    assert not vectors.indexed and (vectors.n, vectors.horizon) == (2, 2)


def test_from_steps_repeats_the_last_state_as_s_H_plus_1():
    traj = Trajectories.from_steps([[0, 1, 2], [2, 2, 0]], [[1, 0, 1], [0, 0, 1]], np.ones((2, 3)))
    np.testing.assert_array_equal(traj.states, [[0, 1, 2, 2], [2, 2, 0, 0]])
    vectors = Trajectories.from_steps(np.arange(6.0).reshape(1, 3, 2), np.zeros((1, 3, 1)), np.zeros((1, 3)))
    np.testing.assert_array_equal(vectors.states[0, -1], [4.0, 5.0])
    with pytest.raises(ValueError, match="states must have shape \\(n, H \\+ 1\\)"):
        Trajectories.from_steps(np.zeros(3, int), np.zeros((1, 3), int), np.zeros((1, 3)))


def test_from_steps_gives_the_gradient_of_the_same_trajectories_sampled():
    """A sampled batch rebuilt from its steps alone has the same REINFORCE estimate (s_(H+1) is never read)."""
    mdp = gridworld(0.2, size=3)
    policy, theta = SoftmaxPolicy(9, 4), np.random.default_rng(0).standard_normal((9, 4))
    traj = sample_trajectories(mdp, policy, theta, 4, 50, np.random.default_rng(1))
    rebuilt = Trajectories.from_steps(traj.states[:, :-1], traj.actions, traj.rewards, traj.mask)
    np.testing.assert_array_equal(
        reinforce_gradient(rebuilt, policy, theta, mdp.gamma), reinforce_gradient(traj, policy, theta, mdp.gamma)
    )


@settings(max_examples=50, deadline=None)
@given(valid_problems())
def test_policy_values_are_the_backward_recursion_written_out_bit_for_bit(problem):
    """Q_t = r + γ P V_{t+1} and V_t = Σ_a π Q_t, step by step as the docstring writes them."""
    P, r, rho, gamma, theta, horizon = problem
    mdp = FiniteMDP(P, r, rho, gamma)
    policy = SoftmaxPolicy(*r.shape)
    pi = policy.probs(theta)
    V_ref = np.zeros((horizon + 2, r.shape[0]))
    Q_ref = np.empty((horizon + 1, *r.shape))
    for t in range(horizon, -1, -1):
        Q_ref[t] = mdp.r + mdp.gamma * mdp.P @ V_ref[t + 1]
        V_ref[t] = np.sum(pi * Q_ref[t], axis=1)
    V, Q = policy_values(mdp, policy, theta, horizon)
    np.testing.assert_array_equal(V, V_ref)
    np.testing.assert_array_equal(Q, Q_ref)
