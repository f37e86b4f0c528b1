r"""Inverse-CDF sampling of one step of a finite MDP, a fixed handful of array operations per step.

:func:`lib.mdp.sample_trajectories` draws the pair :math:`(a_t, s_{t+1})` of every live
trajectory at once from the joint law :math:`\pi_\theta(a \mid s_t)\, P(s' \mid s_t, a)`, with one
uniform number :math:`u \in [0, 1)` per trajectory: the outcome is the first one whose
cumulative probability exceeds :math:`u` (the inverse CDF). The search for it starts at a
guide table entry (Chen and Asau) and needs at most a few comparisons, whatever the number
of outcomes.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["GUIDE_ENTRIES", "StepTable", "draw", "guide_table", "scaled_cdf", "step_table"]


def scaled_cdf(probs: np.ndarray) -> np.ndarray:
    """Row-wise cumulative sums scaled so that each row ends at exactly 1.

    Rows are probability vectors only to within 1e-8; without the scaling a uniform
    draw above the last cumulative sum would land on a trailing outcome of
    probability 0. After it, every entry from the last positive probability on is
    exactly 1, so a draw ``u < 1`` never selects an outcome of probability 0.
    """
    cdf = np.cumsum(probs, axis=-1)
    return cdf / cdf[..., -1:]


class StepTable(NamedTuple):
    r"""The joint law of one step, :math:`(a, s') \sim \pi(a \mid s)\, P(s' \mid s, a)`, per state.

    Row ``s`` lists the ``K`` pairs of positive probability (padded with pairs of
    probability 0 at the end); outcome ``o = s K + j`` is the ``j``-th pair of row ``s``.

    Attributes
    ----------
    cdf : numpy.ndarray, shape (S K,)
        Cumulative probabilities of each row (from :func:`scaled_cdf`), flattened.
    guide : numpy.ndarray, shape (S G,)
        ``guide[s G + c]`` is the first outcome of row ``s`` whose cumulative
        probability exceeds ``c / G``: the start of the search for a draw in
        :math:`[c/G, (c+1)/G)`.
    cells : int
        ``G``, a power of two, so that ``u * G`` and ``cdf * G`` are exact.
    rounds : int
        The largest number of cumulative probabilities strictly inside one cell:
        that many comparisons finish every search.
    action, next_state : numpy.ndarray, shape (S K,)
        The pair :math:`(a, s')` of each outcome (``next_state`` as ``intp``, an index
        into the tables).
    """

    cdf: np.ndarray
    guide: np.ndarray
    cells: int
    rounds: int
    action: np.ndarray
    next_state: np.ndarray


GUIDE_ENTRIES = 1 << 20


def guide_table(cdf: np.ndarray) -> tuple[np.ndarray, int, int]:
    """The guide table of the rows of ``cdf`` (R, K) from :func:`scaled_cdf`: ``(guide, cells, rounds)``.

    ``cells`` is a power of two of about 16 K (fewer when R is large), so ``cdf * cells``
    is exact and ``guide[r, c] = #{j : cdf[r, j] <= c / cells}`` is a count of ceilings.
    ``guide`` is returned flat, as indices into ``cdf.ravel()``.
    """
    n_rows, k = cdf.shape
    width = 1 << (k - 1).bit_length()
    cells = width << max(0, min(4, (GUIDE_ENTRIES // (n_rows * width)).bit_length() - 1))
    scaled = cdf * cells
    offset = np.arange(n_rows)[:, None] * (cells + 1)
    count = np.bincount((np.ceil(scaled).astype(np.intp) + offset).ravel(), minlength=n_rows * (cells + 1))
    guide = np.cumsum(count.reshape(n_rows, cells + 1)[:, :cells], axis=1) + np.arange(n_rows)[:, None] * k
    inside = np.floor(scaled) != scaled
    crowded = np.bincount((np.floor(scaled).astype(np.intp) + offset)[inside], minlength=1)
    return guide.ravel(), cells, int(crowded.max())


def step_table(P: np.ndarray, pi: np.ndarray) -> StepTable:
    """The :class:`StepTable` of the kernel ``P`` (S, A, S) under the policy table ``pi`` (S, A)."""
    n_s, n_a = pi.shape
    joint = (pi[:, :, None] * P).reshape(n_s, n_a * n_s)
    positive = joint > 0
    k = max(int(positive.sum(axis=1).max()), 1)
    pairs = np.argsort(~positive, axis=1, kind="stable")[:, :k]
    cdf = scaled_cdf(joint[np.arange(n_s)[:, None], pairs])
    guide, cells, rounds = guide_table(cdf)
    return StepTable(
        cdf=cdf.ravel(),
        guide=guide,
        cells=cells,
        rounds=rounds,
        action=(pairs // n_s).astype(np.min_scalar_type(max(n_a - 1, 0))).ravel(),
        next_state=(pairs % n_s).ravel(),
    )


def draw(table: StepTable, s: np.ndarray, u: np.ndarray) -> np.ndarray:
    r"""Inverse-CDF sampling of one outcome per row ``s[i]`` for the uniform draw ``u[i]`` in [0, 1).

    The outcome is the first ``o`` of row ``s[i]`` with ``cdf[o] > u[i]`` (exactly the
    inverse CDF), found by starting at the guide entry of the cell of ``u[i]`` and
    stepping past at most ``rounds`` cumulative probabilities (Chen and Asau's guide
    table): a fixed handful of array operations whatever the number of outcomes.
    """
    o = table.guide.take(s * table.cells + (u * table.cells).astype(np.intp))
    for _ in range(table.rounds):
        o += u >= table.cdf.take(o)
    return o


