"""Questions of chapters/exercises/01_pendulum_exercises.ipynb: public checks and graded cases."""

import numpy as np

from lib.grading.spec import Case, Exercise, Question, lazy
from lib.pendulum import euler_step, step_distribution

_S = np.array([[0.7, -1.2], [-2.5, 0.4], [np.pi - 0.1, 2.0]])


def _equilibria(lo, hi):
    k = np.arange(np.ceil(lo / np.pi), np.floor(hi / np.pi) + 1)
    return np.stack([k * np.pi, np.zeros_like(k)], axis=1)


_s3, _sig3 = np.array([0.3, 0.1]), np.array([0.01, 0.05])

EXERCISE = Exercise("01_pendulum_exercises", (
    Question("q1", "euler_step", "Euler step of the pendulum", public=(
        Case("upright at rest stays put", expected=np.zeros(2), atol=1e-12, rtol=0,
             args=(np.zeros(2), 0.1), hint="s = (0, 0) is an equilibrium: f(s) = s."),
        Case("tilted and moving", expected=lazy(euler_step, np.array([0.2, -0.5]), 0.05),
             atol=1e-10, rtol=1e-8, args=(np.array([0.2, -0.5]), 0.05),
             hint="s1 + δ s2 and s2 + δ m g sin(s1), with the old state on the right."),
        Case("batch of states, m = 2", expected=lazy(euler_step, np.array([[0.1, 0.0], [3.0, 1.0]]),
                                                   0.1, 2.0),
             atol=1e-10, rtol=1e-8, args=(np.array([[0.1, 0.0], [3.0, 1.0]]), 0.1, 2.0),
             hint="Index the last axis (s[..., 0], s[..., 1]) so that a batch works too."),
    ), hidden=(
        Case("one state, default m and g", expected=lazy(euler_step, _S[0], 0.02),
             atol=1e-10, rtol=1e-9, args=(_S[0], 0.02)),
        Case("one state, m = 0.5, g = 3.7", expected=lazy(euler_step, _S[1], 0.1, 0.5, 3.7),
             atol=1e-10, rtol=1e-9, args=(_S[1], 0.1, 0.5, 3.7)),
        Case("batch of three states", expected=lazy(euler_step, _S, 0.05, 1.5),
             atol=1e-10, rtol=1e-9, args=(_S, 0.05, 1.5)),
    )),
    Question("q2", "equilibria", "Equilibria of the Euler map with sympy", public=(
        Case("angles in [-1, 4]", expected=np.array([[0.0, 0.0], [np.pi, 0.0]]), atol=1e-9, rtol=0,
             args=(0.1, 1.0, 9.81, -1.0, 4.0), unordered_rows=True,
             hint="Solve f(s) = s: s2 = 0 and sin(s1) = 0 on the interval."),
        Case("angles in [-4, 1], m = 2", expected=np.array([[-np.pi, 0.0], [0.0, 0.0]]), atol=1e-9,
             rtol=0, args=(0.05, 2.0, 9.81, -4.0, 1.0), unordered_rows=True,
             hint="Return an array of shape (n, 2), one row (s1, s2) per equilibrium."),
    ), hidden=(
        Case("five equilibria in [-7, 7]", expected=_equilibria(-7.0, 7.0), atol=1e-9, rtol=0,
             args=(0.02, 1.0, 9.81, -7.0, 7.0), unordered_rows=True),
        Case("one equilibrium in [0.5, 4]", expected=_equilibria(0.5, 4.0), atol=1e-9, rtol=0,
             args=(0.3, 0.2, 9.81, 0.5, 4.0), unordered_rows=True),
    )),
    Question("q3", "step_mean_cov", "Mean and covariance of the noisy step", public=(
        Case("sigma = (0.01, 0.05)", expected=lazy(step_distribution, _s3, 0.1, _sig3), atol=1e-12,
             rtol=1e-8, args=(_s3, 0.1, _sig3),
             hint="The covariance holds variances: diag(σ1², σ2²), not diag(σ1, σ2)."),
        Case("no noise", expected=lazy(step_distribution, _s3, 0.1, np.zeros(2)), atol=1e-12,
             rtol=1e-8, args=(_s3, 0.1, np.zeros(2)),
             hint="Return a tuple (mean, cov) with shapes (2,) and (2, 2)."),
    ), hidden=(
        Case("sigma = (0.2, 0.03)", expected=lazy(step_distribution, _S[0], 0.05, [0.2, 0.03]),
             atol=1e-12, rtol=1e-9, args=(_S[0], 0.05, np.array([0.2, 0.03]))),
        Case("sigma = (0.5, 1.5), m = 2, g = 1", expected=lazy(
            step_distribution, _S[2], 0.1, [0.5, 1.5], 2.0, 1.0),
            atol=1e-12, rtol=1e-9, args=(_S[2], 0.1, np.array([0.5, 1.5]), 2.0, 1.0)),
    )),
))
