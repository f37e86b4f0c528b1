"""Questions of chapters/exercises/05_estimators_exercises.ipynb: public checks and graded cases."""

import sympy as sp

from lib.grading.spec import Case, Exercise, Question, Variant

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
