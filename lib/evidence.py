r"""The chapters' evidence: stating a checked claim, showing a formula, and the tests behind them.

A chapter states a claim and then runs a computation that could refute it. :func:`check`
raises :class:`AssertionError` with the claim when the computation disagrees, and prints
``check passed: <claim>`` when it agrees, so a wrong claim stops the notebook (and the
book's build). The numerical tools the checks use live here too:

* central finite differences, :math:`\partial_i f(x) \approx (f(x + \varepsilon e_i) -
  f(x - \varepsilon e_i)) / (2\varepsilon)`, whose error is :math:`O(\varepsilon^2)`;
* Pearson's :math:`\chi^2` goodness-of-fit test, :math:`X^2 = \sum_j (O_j - E_j)^2 / E_j`,
  with cells of small expected count pooled, and its exact tail probability
  :math:`\Pr(\chi^2_k > X^2) = \Gamma(k/2, X^2/2) / \Gamma(k/2)`;
* the acceptance region of a binomial count: if :math:`X \sim \operatorname{Bin}(n, p)`,
  the integers :math:`[k_{lo}, k_{hi}]` with :math:`\Pr(X < k_{lo}) \le \alpha/2` and
  :math:`\Pr(X > k_{hi}) \le \alpha/2`, from the exact probability mass function.

Not to be confused with ``lib.grading.check``, the students' feedback on exercises.
"""

from __future__ import annotations

import math
import sys
import textwrap
from typing import NamedTuple

import numpy as np

from ._checks import as_float_array, check_integer, check_positive, check_probability

__all__ = [
    "check",
    "show",
    "central_differences",
    "directional_difference",
    "ChiSquare",
    "chi_square_test",
    "binomial_pmf",
    "binomial_acceptance",
]

WIDTH = 76
"""Printed claims are wrapped to this many characters (what the book's output column shows at
1280 px); continuation lines are indented by 4."""


def check(condition, claim: str) -> None:
    """Raise ``AssertionError(claim)`` unless ``condition`` holds; otherwise print the claim.

    The printed claim, wrapped at ``WIDTH`` (76) characters, is written in one piece, so that a
    notebook kernel never splits it into two outputs.

    Parameters
    ----------
    condition : bool or numpy.bool_
        The outcome of a computation that could have refuted the claim.
    claim : str
        The claim, in words; printed as ``check passed: <claim>``.
    """
    if not isinstance(claim, str) or not claim:
        raise TypeError(f"claim must be a non-empty string, got {claim!r}")
    if not isinstance(condition, bool | np.bool_):
        raise TypeError(f"condition must be a bool, got {type(condition).__name__} (reduce arrays with all/any)")
    if not condition:
        raise AssertionError(claim)
    sys.stdout.write(textwrap.fill(f"check passed: {claim}", WIDTH, subsequent_indent="    ") + "\n")


def show(*parts) -> None:
    """Display one formula made of LaTeX strings and SymPy expressions, in that order."""
    import sympy as sp
    from IPython.display import Math, display

    display(Math(" ".join(p if isinstance(p, str) else sp.latex(p) for p in parts)))


def central_differences(f, x, eps: float = 1e-6) -> np.ndarray:
    r"""Central finite differences of ``f`` in every coordinate of ``x``.

    Parameters
    ----------
    f : callable
        Maps an array of the shape of ``x`` to a number or an array of any shape ``out``.
    x : array_like
        The point.
    eps : float
        The step :math:`\varepsilon > 0`.

    Returns
    -------
    numpy.ndarray, shape ``out + x.shape``
        Entry ``[..., i]`` is :math:`(f(x + \varepsilon e_i) - f(x - \varepsilon e_i)) / (2\varepsilon)`.
    """
    x = as_float_array(x, "x")
    eps = check_positive(eps, "eps")
    columns = []
    for i in range(x.size):
        step = np.zeros(x.size)
        step[i] = eps
        step = step.reshape(x.shape)
        columns.append((np.asarray(f(x + step), float) - np.asarray(f(x - step), float)) / (2 * eps))
    out = np.stack(columns, axis=-1)
    return out.reshape(out.shape[:-1] + x.shape)


def directional_difference(f, x, direction, eps: float = 1e-6):
    r"""The central difference :math:`(f(x + \varepsilon d) - f(x - \varepsilon d)) / (2\varepsilon)`.

    Parameters
    ----------
    f : callable
        Maps an array of the shape of ``x`` to a number or an array.
    x, direction : array_like, same shape
    eps : float

    Returns
    -------
    float or numpy.ndarray, the shape of ``f(x)``
    """
    x = as_float_array(x, "x")
    direction = as_float_array(direction, "direction", shape=x.shape)
    eps = check_positive(eps, "eps")
    up, down = np.asarray(f(x + eps * direction), float), np.asarray(f(x - eps * direction), float)
    diff = (up - down) / (2 * eps)
    return float(diff) if diff.ndim == 0 else diff


class ChiSquare(NamedTuple):
    """The outcome of :func:`chi_square_test`."""

    statistic: float
    """Pearson's :math:`X^2` over the cells after pooling."""
    dof: int
    """Degrees of freedom :math:`k` = number of cells after pooling minus one."""
    p_value: float
    """:math:`\\Pr(\\chi^2_k > X^2)`, exact (regularized upper incomplete gamma function)."""
    pooled: int
    """How many cells had an expected count below ``min_expected`` and were pooled into one."""


def chi_square_test(observed, expected, min_expected: float = 5.0) -> ChiSquare:
    r"""Pearson's goodness-of-fit test of counts against expected counts.

    Cells with expected count below ``min_expected`` are pooled into one cell (the
    :math:`\chi^2` approximation needs :math:`E_j \gtrsim 5`). The tail probability is
    :math:`\Gamma(k/2, X^2/2)/\Gamma(k/2)`, computed with mpmath (a SymPy dependency).

    Parameters
    ----------
    observed : array_like, shape (m,)
        Counts :math:`O_j \ge 0`.
    expected : array_like, shape (m,)
        Expected counts :math:`E_j > 0` with the same total as ``observed``.
    min_expected : float

    Returns
    -------
    ChiSquare
    """
    observed = as_float_array(observed, "observed")
    expected = as_float_array(expected, "expected", shape=observed.shape)
    min_expected = check_positive(min_expected, "min_expected")
    if observed.ndim != 1 or observed.size < 2:
        raise ValueError(f"observed must be a vector of at least 2 counts, got shape {observed.shape}")
    if np.any(observed < 0) or np.any(expected <= 0):
        raise ValueError("observed counts must be >= 0 and expected counts > 0")
    if not math.isclose(observed.sum(), expected.sum(), rel_tol=1e-9):
        raise ValueError(f"observed and expected must have the same total, got {observed.sum()} and {expected.sum()}")
    small = expected < min_expected
    obs, exp = observed[~small], expected[~small]
    if small.any():
        obs, exp = np.append(obs, observed[small].sum()), np.append(exp, expected[small].sum())
    if obs.size < 2:
        raise ValueError("after pooling the small cells fewer than 2 cells are left; use more samples")
    stat = float(np.sum((obs - exp) ** 2 / exp))
    dof = obs.size - 1
    import mpmath

    p = float(mpmath.gammainc(dof / 2, stat / 2, mpmath.inf, regularized=True))
    return ChiSquare(stat, dof, p, int(small.sum()))


def binomial_pmf(n: int, p: float) -> np.ndarray:
    r"""The probabilities :math:`\binom{n}{k} p^k (1-p)^{n-k}`, :math:`k = 0, \dots, n`.

    Returns
    -------
    numpy.ndarray, shape (n + 1,)
    """
    n = check_integer(n, "n")
    p = check_probability(p, "p")
    k = np.arange(n + 1)
    if p in (0.0, 1.0):
        return (k == (n if p == 1.0 else 0)).astype(float)
    log_comb = np.array([math.lgamma(n + 1) - math.lgamma(j + 1) - math.lgamma(n - j + 1) for j in k])
    return np.exp(log_comb + k * math.log(p) + (n - k) * math.log1p(-p))


def binomial_acceptance(n: int, p: float, alpha: float = 0.01) -> tuple[int, int]:
    r"""The central acceptance region of a :math:`\operatorname{Bin}(n, p)` count at level ``alpha``.

    Returns the largest :math:`k_{lo}` with :math:`\Pr(X < k_{lo}) \le \alpha/2` and the
    smallest :math:`k_{hi}` with :math:`\Pr(X > k_{hi}) \le \alpha/2`; a count outside
    :math:`[k_{lo}, k_{hi}]` has probability at most :math:`\alpha` when the model is right.

    Parameters
    ----------
    n : int
    p : float
        Success probability in :math:`[0, 1]`.
    alpha : float
        In :math:`(0, 1)`.

    Returns
    -------
    tuple of int
        :math:`(k_{lo}, k_{hi})`.
    """
    alpha = check_probability(alpha, "alpha")
    if not 0 < alpha < 1:
        raise ValueError(f"alpha must lie in (0, 1), got {alpha}")
    pmf = binomial_pmf(n, p)
    below = np.concatenate([[0.0], np.cumsum(pmf)[:-1]])
    above = np.concatenate([np.cumsum(pmf[::-1])[::-1][1:], [0.0]])
    lo = int(np.flatnonzero(below <= alpha / 2 + 1e-15).max())
    hi = int(np.flatnonzero(above <= alpha / 2 + 1e-15).min())
    return lo, hi
