"""Questions of chapters/exercises/05_estimators_exercises.ipynb: public checks and graded cases."""

import numpy as np
import sympy as sp

from lib.dp import backward_recursion
from lib.grading.spec import Case, Exercise, Question, Variant
from lib.mdp import FiniteMDP, expected_return
from lib.policies import SoftmaxPolicy

_theta = sp.Symbol("theta", positive=True)
_R1, _R2, _b = sp.symbols("R1 R2 b", real=True)
_TWO = {"theta": {"positive": True, "domain": (0.05, 0.95)}, "R1": {"real": True},
        "R2": {"real": True}}
_BASE = {**_TWO, "b": {"real": True}}

_VAR = _R1**2 / _theta + _R2**2 / (1 - _theta) - (_R1 - _R2) ** 2
_VAR_B = (_R1 - _b) ** 2 / _theta + (_R2 - _b) ** 2 / (1 - _theta) - (_R1 - _R2) ** 2
_BEST = (1 - _theta) * _R1 + _theta * _R2

_SETUP = """
theta = sp.Symbol("theta", positive=True)
R1, R2, b = sp.symbols("R1 R2 b", real=True)
"""


def _symbolic(qid, target, title, reference, symbols, points, hints, wrong, right):
    return Question(qid, target, title, kind="value", answer="symbolic", symbols=symbols, public=(
        Case("your expression", expected=reference, atol=0, rtol=1e-8, hint=hints),
    ), hidden=(
        Case("equivalent to the reference", expected=reference, atol=0, rtol=1e-8, points=points),
    ), wrong=tuple(Variant(n, _SETUP + s) for n, s in wrong),
        right=tuple(Variant(n, _SETUP + s) for n, s in right))


# q27: a 3-state MDP where the uniform policy reaches 44% of the optimum J*_H.
_P27 = np.array([[[0.9, 0.1, 0.0], [0.1, 0.0, 0.9]], [[0.8, 0.2, 0.0], [0.0, 0.9, 0.1]],
                 [[0.0, 0.1, 0.9], [0.5, 0.5, 0.0]]])
_R27 = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
_RHO27, _GAMMA27, _H27 = np.array([1.0, 0.0, 0.0]), 0.9, 4


def _fraction_of_optimum(theta) -> float:
    """J_H of the softmax policy with logits theta, divided by the optimal J*_H (exact)."""
    mdp = FiniteMDP(_P27, _R27, _RHO27, _GAMMA27)
    best = float(_RHO27 @ backward_recursion(_P27, _R27, _H27 + 1, gamma=_GAMMA27)[0][0])
    theta = np.asarray(theta, dtype=float).reshape(_R27.shape)
    return expected_return(mdp, SoftmaxPolicy(*_R27.shape), theta, _H27) / best


def _trained(seed, points=2.0, hint=""):
    return Case(f"seed {seed}: J_H reaches 90% of the optimum", expected=1.0, atol=0.1, rtol=0,
                args=(_P27, _R27, _RHO27, _GAMMA27, _H27, 200, 16, 0.5, seed), points=points,
                measure=_fraction_of_optimum, hint=hint)


_REINFORCE = """
def train_reinforce(P, r, rho, gamma, horizon, n_iter, n_traj, step, seed):
    P, r, rho = (np.asarray(v, dtype=float) for v in (P, r, rho))
    n_s, n_a = r.shape
    rng = np.random.default_rng(seed)
    theta = np.zeros((n_s, n_a))
    discount = gamma ** np.arange(horizon + 1)
    for _ in range(n_iter):
        z = theta - theta.max(axis=1, keepdims=True)
        pi = np.exp(z) / np.exp(z).sum(axis=1, keepdims=True)
        grad = np.zeros_like(theta)
        for _ in range(n_traj):
            s = rng.choice(n_s, p=rho)
            scores, rewards = [], []
            for t in range(horizon + 1):
                a = rng.choice(n_a, p=pi[s])
                score = np.zeros_like(theta)
                score[s] -= pi[s]
                score[s, a] += 1.0
                scores.append(score)
                rewards.append(discount[t] * r[s, a])
                s = rng.choice(n_s, p=P[s, a])
            {weights}
            grad += sum(w * g for w, g in zip(weights, scores))
        theta = theta {sign} step * grad / n_traj
    return theta
"""

EXERCISE = Exercise("05_estimators_exercises", (
    _symbolic("q15", "variance_two_action", "The variance of the two-action estimator", _VAR, _TWO,
              3.0, ("The estimate from one sample takes two values; its variance is E[X^2] - E[X]^2.",
                    "E[X] is the exact gradient R1 - R2; for E[X^2] weight each squared value by "
                    "its probability."),
              wrong=[("E[X^2] without the squared mean",
                      "variance_two_action = R1**2 / theta + R2**2 / (1 - theta)\n"),
                     ("the mean not squared",
                      "variance_two_action = R1**2 / theta + R2**2 / (1 - theta) - (R1 - R2)\n")],
              right=[("the variance of a two-point law, theta (1 - theta) (x1 - x2)^2",
                      "variance_two_action = theta * (1 - theta) * (R1 / theta + R2 / (1 - theta))**2\n")]),
    _symbolic("q16", "variance_baseline", "The variance with a constant baseline", _VAR_B, _BASE,
              2.0, ("Replace R(a) by R(a) - b in the estimate; the mean does not change.",
                    "E[X] is still R1 - R2 (the baseline term has mean zero); redo E[X^2]."),
              wrong=[("the baseline dropped",
                      "variance_baseline = R1**2 / theta + R2**2 / (1 - theta) - (R1 - R2)**2\n"),
                     ("the mean shifted by the baseline",
                      "variance_baseline = ((R1 - b)**2 / theta + (R2 - b)**2 / (1 - theta)"
                      " - (R1 - R2 - b)**2)\n")],
              right=[("the two-point form", "variance_baseline = theta * (1 - theta) * "
                      "((R1 - b) / theta + (R2 - b) / (1 - theta))**2\n")]),
    _symbolic("q26", "mean_with_baseline", "Why a constant baseline leaves the estimate unbiased",
              _R1 - _R2, _BASE, 1.0,
              ("Take the expectation over the two actions, each with its probability.",
               "The baseline's term is b times the expected score; compute that expectation."),
              wrong=[("the baseline subtracted from the mean",
                      "mean_with_baseline = R1 - R2 - b\n"),
                     ("the probabilities left out",
                      "mean_with_baseline = (R1 - b) / theta - (R2 - b) / (1 - theta)\n")],
              right=[("the sum over the actions, unsimplified",
                      "mean_with_baseline = theta * (R1 - b) / theta"
                      " - (1 - theta) * (R2 - b) / (1 - theta)\n")]),
    _symbolic("q17", "best_baseline", "The baseline of least variance", _BEST, _TWO, 2.0,
              ("Minimize your variance of q16 over b.",
               "The variance is a quadratic in b: set its derivative in b to zero."),
              wrong=[("the mean reward", "best_baseline = theta * R1 + (1 - theta) * R2\n"),
                     ("the plain average", "best_baseline = (R1 + R2) / 2\n")],
              right=[("solved by sympy", "var = (R1 - b)**2 / theta + (R2 - b)**2 / (1 - theta)\n"
                      "best_baseline = sp.solve(sp.diff(var, b), b)[0]\n")]),
    Question("q18", "samples_to_halve", "How many more samples halve the error", kind="value",
             public=(
                 Case("a number", expected=4.0, atol=1e-9, rtol=0,
                      hint=("The standard deviation of a mean of N independent samples falls "
                            "like a power of N.",
                            "Which power of N? Solve c / sqrt(k N) = c / (2 sqrt(N)) for k.")),
             ), hidden=(
                 Case("the factor", expected=4.0, atol=1e-9, rtol=0, points=1.0),
             ), wrong=(
                 Variant("twice as many", "samples_to_halve = 2\n"),
                 Variant("sqrt(2) times as many", "samples_to_halve = 2 ** 0.5\n"),
             ), right=(
                 Variant("an int", "samples_to_halve = 2**2\n"),
             )),
    Question("q27", "train_reinforce", "REINFORCE on a small MDP", public=(
        _trained(7, points=0.0, hint=(
            "Each iteration: sample n_traj trajectories with the current softmax policy, estimate "
            "the gradient, take one step of gradient ascent.",
            "Weight the score of each whole trajectory by its discounted return, average over "
            "the trajectories, and add step times that average to theta.")),
    ), hidden=(_trained(11), _trained(12)), wrong=(
        Variant("gradient descent", _REINFORCE.format(weights="weights = [sum(rewards)] * len(scores)",
                                                      sign="-")),
        Variant("each score weighted by its own reward only",
                _REINFORCE.format(weights="weights = rewards", sign="+")),
    ), right=(
        Variant("reward-to-go weights", _REINFORCE.format(
            weights="weights = np.cumsum(rewards[::-1])[::-1]", sign="+")),
    )),
    Question("q19", "trajectory_score_depends_on", "What the score of a trajectory depends on",
             kind="value", answer="choice", options=("A", "B", "C"), hidden=(
                 Case("the right option", expected="A", atol=0, rtol=0),
             ), wrong=(
                 Variant("the transition kernel too", 'trajectory_score_depends_on = "B"\n'),
                 Variant("the initial distribution too", 'trajectory_score_depends_on = "C"\n'),
             ), right=(
                 Variant("lower case", 'trajectory_score_depends_on = "a"\n'),
             )),
))
