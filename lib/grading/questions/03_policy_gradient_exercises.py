"""Questions of chapters/exercises/03_policy_gradient_exercises.ipynb: public checks and graded cases."""

import numpy as np

from lib.gradients import reinforce_gradient, reward_to_go
from lib.grading.spec import Case, Exercise, Question, lazy
from lib.mdp import Trajectories
from lib.policies import SoftmaxPolicy


def _two_action(theta, rewards, actions):
    """Closed form: (n0 R1 / θ - n1 R2 / (1 - θ)) / N."""
    n0, n1 = np.sum(actions == 0), np.sum(actions == 1)
    return (n0 * rewards[0] / theta - n1 * rewards[1] / (1 - theta)) / actions.size


def _score(theta, s, a):
    return lambda: SoftmaxPolicy(*theta.shape).grad_log_prob(theta, [s], [a])[0]


def _reinforce(theta, states, actions, rewards, gamma):
    def ref():
        n, steps = actions.shape
        padded = np.concatenate([states, states[:, -1:]], axis=1).astype(np.uint64)
        traj = Trajectories(padded, actions.astype(np.uint64), np.asarray(rewards, dtype=float),
                            np.ones((n, steps), dtype=bool))
        return reinforce_gradient(traj, SoftmaxPolicy(*theta.shape), theta, gamma)
    return ref


_rng = np.random.default_rng(31)
_acts = _rng.integers(0, 2, size=50)
_theta8 = _rng.normal(size=(4, 3))
_big8 = np.array([[1000.0, 999.0, -1000.0], [0.0, 0.0, 0.0]])
_rew9 = _rng.integers(0, 3, size=(3, 6)).astype(float)
_theta10 = _rng.normal(size=(3, 2))
_states10 = _rng.integers(0, 3, size=(5, 4))
_actions10 = _rng.integers(0, 2, size=(5, 4))
_rewards10 = _rng.normal(size=(5, 4))

_t0, _t1 = np.zeros((2, 3)), np.array([[1.0, 2.0], [800.0, 0.0]])
_r9 = np.array([[1.0, 0.0, 2.0]])
_r9b = np.array([[0.0, 1.0], [2.0, 3.0]])
_theta_p10 = np.zeros((2, 2))
_states_p10 = np.array([[0, 1], [0, 0]])
_actions_p10 = np.array([[1, 0], [0, 0]])
_rewards_p10 = np.array([[1.0, 1.0], [0.0, 0.0]])

EXERCISE = Exercise("03_policy_gradient_exercises", (
    Question("q7", "two_action_gradient", "The two-action log-derivative estimate", public=(
        Case("θ = 0.5, actions 0, 0, 1", expected=(2 * 3.0 / 0.5 - 1.0 / 0.5) / 3, atol=1e-12,
             rtol=1e-10, args=(0.5, np.array([3.0, 1.0]), np.array([0, 0, 1])),
             hint="d/dθ log θ = 1/θ for action 0 and d/dθ log(1-θ) = -1/(1-θ) for action 1."),
        Case("θ = 0.2, one action 1", expected=-2.0 / 0.8, atol=1e-12, rtol=1e-10,
             args=(0.2, np.array([5.0, 2.0]), np.array([1])),
             hint="Average R(a_i) d/dθ log π(a_i) over the samples."),
    ), hidden=(
        Case("θ = 0.3, 50 sampled actions", expected=_two_action(0.3, np.array([2.0, -1.0]), _acts),
             atol=1e-10, rtol=1e-9, args=(0.3, np.array([2.0, -1.0]), _acts)),
        Case("θ = 0.9, all actions 0", expected=_two_action(0.9, np.array([4.0, 1.0]),
                                                          np.zeros(7, dtype=int)),
             atol=1e-10, rtol=1e-9, args=(0.9, np.array([4.0, 1.0]), np.zeros(7, dtype=int))),
    )),
    Question("q8", "softmax_grad_log_pi", "The softmax score ∇ log π", public=(
        Case("uniform policy, s = 1, a = 2", expected=_score(_t0, 1, 2), atol=1e-12, rtol=1e-10,
             args=(_t0, 1, 2), hint="Row s is e_a - π(·|s); every other row is zero."),
        Case("large logits (800)", expected=_score(_t1, 1, 1), atol=1e-12, rtol=1e-10,
             args=(_t1, 1, 1), hint="Subtract max(θ[s]) before exponentiating."),
    ), hidden=(
        Case("random 4×3 logits, s = 2, a = 0", expected=_score(_theta8, 2, 0), atol=1e-10,
             rtol=1e-9, args=(_theta8, 2, 0)),
        Case("random 4×3 logits, s = 0, a = 2", expected=_score(_theta8, 0, 2), atol=1e-10,
             rtol=1e-9, args=(_theta8, 0, 2)),
        Case("logits ±1000 (needs the max shift)", expected=_score(_big8, 0, 1), atol=1e-10,
             rtol=1e-9, args=(_big8, 0, 1)),
    )),
    Question("q9", "reward_to_go", "Discounted reward-to-go", public=(
        Case("one trajectory, γ = 0.5, by hand", expected=np.array([[1.5, 0.5, 0.5]]), atol=1e-12,
             rtol=1e-10, args=(_r9, 0.5), hint="G_t = Σ_{k≥t} γ^k r_k keeps γ^k counted from time 0."),
        Case("two trajectories, γ = 0.9", expected=lazy(reward_to_go, _r9b, 0.9), atol=1e-12,
             rtol=1e-10, args=(_r9b, 0.9), hint="Shape (n, H + 1)."),
    ), hidden=(
        Case("3 trajectories, H = 5, γ = 0.8", expected=lazy(reward_to_go, _rew9, 0.8),
             atol=1e-10, rtol=1e-9, args=(_rew9, 0.8)),
        Case("γ = 1 (plain tail sums)", expected=lazy(reward_to_go, _rew9, 1.0),
             atol=1e-10, rtol=1e-9, args=(_rew9, 1.0)),
    )),
    Question("q10", "reinforce_estimate", "REINFORCE from given trajectories", public=(
        Case("two trajectories, uniform policy", expected=_reinforce(
            _theta_p10, _states_p10, _actions_p10, _rewards_p10, 0.9), atol=1e-12, rtol=1e-10,
            args=(_theta_p10, _states_p10, _actions_p10, _rewards_p10, 0.9),
            hint="(1/N) Σ_i R(τ_i) Σ_t ∇ log π(a_t|s_t): average over trajectories, not steps."),
    ), hidden=(
        Case("5 trajectories, H = 3, γ = 0.95", expected=_reinforce(
            _theta10, _states10, _actions10, _rewards10, 0.95),
            atol=1e-10, rtol=1e-9, args=(_theta10, _states10, _actions10, _rewards10, 0.95),
            points=2.0),
        Case("one trajectory, γ = 0.5", expected=_reinforce(
            _theta10, _states10[:1], _actions10[:1], _rewards10[:1], 0.5),
            atol=1e-10, rtol=1e-9, args=(_theta10, _states10[:1], _actions10[:1],
                                         _rewards10[:1], 0.5)),
    )),
))
