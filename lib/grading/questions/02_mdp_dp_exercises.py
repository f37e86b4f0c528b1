"""Questions of chapters/exercises/02_mdp_dp_exercises.ipynb: public checks and graded cases."""

import numpy as np

from lib.dp import backward_recursion
from lib.grading.spec import Case, Exercise, Question
from lib.grid import gridworld
from lib.mdp import FiniteMDP, trajectory_probability
from lib.policies import DirectPolicy


def _problem(seed, n_s, n_a):
    rng = np.random.default_rng(seed)
    return rng.dirichlet(np.ones(n_s), size=(n_s, n_a)), rng.normal(size=(n_s, n_a))


def _small_problem(seed: int, n_s: int, n_a: int):
    rng = np.random.default_rng(seed)
    P = rng.dirichlet(np.ones(n_s), size=(n_s, n_a))
    return P, rng.integers(0, 4, size=(n_s, n_a)).astype(float)


def _values(P, r, K, terminal):
    return lambda: backward_recursion(P, r, K, terminal=terminal)[0]


def _fact1(P, rho, pi, states, actions):
    def ref():
        mdp = FiniteMDP(P, np.zeros(pi.shape), rho, 0.9)
        return float(trajectory_probability(mdp, DirectPolicy(*pi.shape), pi,
                                            states[None], actions[None])[0])
    return ref


_P4, _r4 = _problem(11, 4, 3)
_P5, _r5 = _problem(12, 5, 2)
_T5 = np.random.default_rng(13).normal(size=5)
_rng = np.random.default_rng(14)
_P6 = _rng.dirichlet(np.ones(3), size=(3, 2))
_rho6 = _rng.dirichlet(np.ones(3))
_pi6 = _rng.dirichlet(np.ones(2), size=3)
_grid = gridworld(0.1, size=3).P
_pi_grid = np.full((9, 4), 0.25)

_Pq5, _rq5 = _small_problem(5, 3, 2)
_P1 = np.array([[[1.0], [1.0]]])
_Pq6 = np.array([[[0.5, 0.5], [1.0, 0.0]], [[0.0, 1.0], [0.25, 0.75]]])
_rhoq6 = np.array([0.6, 0.4])
_piq6 = np.array([[0.3, 0.7], [0.9, 0.1]])
_sq6, _aq6 = np.array([0, 1, 1]), np.array([0, 1])

EXERCISE = Exercise("02_mdp_dp_exercises", (
    Question("q4", "transition_kernel", "The gridworld kernel with slip p", public=(
        Case("deterministic 2×2 grid", expected=lambda: gridworld(0.0, size=2).P, atol=1e-12,
             rtol=0, args=(0.0, 2), hint="P[s, a, s'] with shape (size², 4, size²); the goal "
             "(last cell) is absorbing."),
        Case("4×4 grid, p = 0.2", expected=lambda: gridworld(0.2, size=4).P, atol=1e-12,
             rtol=0, args=(0.2, 4), hint="With probability p/N the agent moves to each of the N "
             "neighbours; a move into the wall stays."),
    ), hidden=(
        Case("3×3 grid, p = 0.3", expected=lambda: gridworld(0.3, size=3).P, atol=1e-12, rtol=0,
             args=(0.3, 3)),
        Case("4×4 grid, p = 0 (deterministic)", expected=lambda: gridworld(0.0, size=4).P,
             atol=1e-12, rtol=0, args=(0.0, 4)),
        Case("5×5 grid, p = 1 (always slips)", expected=lambda: gridworld(1.0, size=5).P,
             atol=1e-12, rtol=0, args=(1.0, 5)),
    )),
    Question("q5", "backward_values", "Backward recursion on a small problem", public=(
        Case("one state, rewards 1 and 2, K = 2", expected=np.array([[9.0], [7.0], [5.0]]),
             atol=1e-12, rtol=0, args=(_P1, np.array([[1.0, 2.0]]), 2, np.array([5.0])),
             hint="V_K = terminal, V_t(s) = max_a r(s,a) + Σ P(s'|s,a) V_{t+1}(s')."),
        Case("three states, K = 3", expected=_values(_Pq5, _rq5, 3, np.zeros(3)), atol=1e-10,
             rtol=1e-10, args=(_Pq5, _rq5, 3, np.zeros(3)),
             hint="Return all stages: shape (K + 1, S), V[K] last."),
    ), hidden=(
        Case("4 states, 3 actions, K = 4", expected=_values(_P4, _r4, 4, np.zeros(4)),
             atol=1e-9, rtol=1e-9, args=(_P4, _r4, 4, np.zeros(4))),
        Case("5 states, terminal reward, K = 6", expected=_values(_P5, _r5, 6, _T5),
             atol=1e-9, rtol=1e-9, args=(_P5, _r5, 6, _T5)),
        Case("K = 0 returns the terminal values", expected=_T5[None, :], atol=1e-12, rtol=0,
             args=(_P5, _r5, 0, _T5)),
    )),
    Question("q6", "trajectory_probability", "Probability of a trajectory (Fact 1)", public=(
        Case("two steps, by hand 0.6·0.3·0.5·0.1·0.75", expected=0.6 * 0.3 * 0.5 * 0.1 * 0.75,
             atol=1e-14, rtol=1e-10, args=(_Pq6, _rhoq6, _piq6, _sq6, _aq6),
             hint="ρ(s0) Π_t π(a_t|s_t) P(s_{t+1}|s_t, a_t), with H + 1 actions."),
        Case("same, from lib", expected=_fact1(_Pq6, _rhoq6, _piq6, _sq6, _aq6), atol=1e-14,
             rtol=1e-10, args=(_Pq6, _rhoq6, _piq6, _sq6, _aq6), hint="Return a float."),
    ), hidden=(
        Case("random 3-state MDP, H = 3", expected=_fact1(_P6, _rho6, _pi6, np.array([2, 0, 1, 1, 0]),
                                                         np.array([1, 0, 1, 1])),
             atol=1e-15, rtol=1e-9, args=(_P6, _rho6, _pi6, np.array([2, 0, 1, 1, 0]),
                                          np.array([1, 0, 1, 1]))),
        Case("impossible trajectory in the 3×3 grid", expected=0.0, atol=1e-15, rtol=0,
             args=(_grid, np.eye(9)[0], _pi_grid, np.array([0, 8]), np.array([1]))),
    )),
))
