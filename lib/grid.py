r"""The lecture's gridworld: a square grid of cells, actions ↑ ↓ → ←, with an optional slip.

States are the cells, numbered row by row from the top left:
:math:`s = \text{row} \cdot n + \text{col}`, with :math:`n = 4` in the lecture (16 states).
Actions are ``0, 1, 2, 3 = ↑, ↓, →, ←``.

Transitions. From a cell :math:`s` with grid neighbours :math:`\mathcal N(s)` (the
cells sharing an edge with it; :math:`N = |\mathcal N(s)|` is 2 in a corner, 3 on an
edge, 4 inside):

* with probability :math:`1 - p` the intended move happens; a move into the outer
  wall leaves the agent where it is;
* with probability :math:`p` the agent slips to one of its :math:`N` neighbours,
  each with probability :math:`p / N` (this may be the intended cell).

So :math:`P(s' \mid s, a) = (1 - p)[s' = \text{move}(s, a)] + \tfrac pN [s' \in \mathcal N(s)]`,
and :math:`p = 0` is the deterministic grid.

Goal and rewards. The goal cell (the bottom-right corner by default) is absorbing:
every action keeps the agent there with reward 0. Elsewhere the reward is the
probability of entering the goal, :math:`r(s, a) = P(\text{goal} \mid s, a)`, i.e. the
expected value of a reward of 1 for arriving. If :math:`T` is the time of the action
with which a trajectory first enters the goal (so that :math:`s_{T+1}` is the goal), its
expected return is :math:`\gamma^T`, and :math:`J = \mathbb E[\gamma^T]`, so maximizing
:math:`J` means reaching the goal quickly. The start
distribution :math:`\rho` is a point mass on the start cell (the top-left corner by
default).
"""

from __future__ import annotations

import numpy as np

from ._checks import check_integer, check_probability
from .mdp import FiniteMDP

__all__ = ["ACTIONS", "ARROWS", "MOVES", "gridworld", "coords", "neighbours", "move",
           "draw_grid", "draw_policy", "draw_values", "draw_kernel"]

ACTIONS = ("up", "down", "right", "left")
"""Action names, in index order."""

ARROWS = ("↑", "↓", "→", "←")
"""Action symbols, in index order."""

MOVES = ((-1, 0), (1, 0), (0, 1), (0, -1))
"""(row, column) displacement of each action."""


def coords(state: int, size: int = 4) -> tuple[int, int]:
    """The ``(row, col)`` of a state, row 0 at the top."""
    return divmod(int(state), size)


def move(state: int, action: int, size: int = 4) -> int:
    """The cell the intended move leads to (the same cell at a wall)."""
    row, col = coords(state, size)
    dr, dc = MOVES[action]
    r2, c2 = row + dr, col + dc
    if 0 <= r2 < size and 0 <= c2 < size:
        return r2 * size + c2
    return int(state)


def neighbours(state: int, size: int = 4) -> list[int]:
    """The cells sharing an edge with ``state``, in the order ↑ ↓ → ←."""
    return [move(state, a, size) for a in range(4) if move(state, a, size) != state]


def gridworld(
    p: float = 0.0,
    *,
    size: int = 4,
    goal: int | None = None,
    start: int = 0,
    gamma: float = 0.9,
) -> FiniteMDP:
    r"""The gridworld as a :class:`~lib.mdp.FiniteMDP`.

    Parameters
    ----------
    p : float
        Slip probability in :math:`[0, 1]`; 0 gives the deterministic grid.
    size : int
        Side :math:`n \ge 2` of the grid; :math:`n^2` states.
    goal : int, optional
        The absorbing goal cell; the bottom-right corner :math:`n^2 - 1` by default.
    start : int
        The start cell, :math:`\rho = \delta_{\text{start}}`.
    gamma : float
        Discount in :math:`(0, 1]`.

    Returns
    -------
    FiniteMDP
        ``P`` of shape ``(n², 4, n²)``, ``r`` of shape ``(n², 4)``.
    """
    p = check_probability(p, "p")
    size = check_integer(size, "size", minimum=2)
    n_s = size * size
    goal = n_s - 1 if goal is None else check_integer(goal, "goal")
    start = check_integer(start, "start")
    for name, value in (("goal", goal), ("start", start)):
        if value >= n_s:
            raise ValueError(f"{name} must be a cell index in 0 … {n_s - 1}, got {value}")
    P = np.zeros((n_s, 4, n_s))
    for s in range(n_s):
        nb = neighbours(s, size)
        for a in range(4):
            P[s, a, move(s, a, size)] += 1.0 - p
            P[s, a, nb] += p / len(nb)
    r = P[:, :, goal].copy()
    P[goal] = 0.0
    P[goal, :, goal] = 1.0
    r[goal] = 0.0
    rho = np.zeros(n_s)
    rho[start] = 1.0
    return FiniteMDP(P, r, rho, gamma)


def _size(n_states: int) -> int:
    size = int(round(np.sqrt(n_states)))
    if size * size != n_states:
        raise ValueError(f"a square grid has a square number of states, got {n_states}")
    return size


def draw_grid(ax, size: int = 4, goal: int | None = None, start: int | None = 0, labels: bool = True):
    """Draw the empty grid with cell numbers, the start (S) and the goal (G)."""
    goal = size * size - 1 if goal is None else goal
    ax.set_xlim(-0.5, size - 0.5)
    ax.set_ylim(size - 0.5, -0.5)
    ax.set_aspect("equal")
    ax.set_xticks(np.arange(size))
    ax.set_yticks(np.arange(size))
    ax.set_xlabel("column")
    ax.set_ylabel("row")
    ax.grid(False)
    for k in range(size + 1):
        ax.axhline(k - 0.5, color="0.6", lw=0.8)
        ax.axvline(k - 0.5, color="0.6", lw=0.8)
    for s in range(size * size):
        row, col = coords(s, size)
        tag = {goal: "G", start: "S"}.get(s, "")
        if labels:
            ax.text(col - 0.42, row - 0.42, f"{s}{' ' + tag if tag else ''}", fontsize=7,
                    va="top", ha="left", color="0.3")
    gr, gc = coords(goal, size)
    ax.add_patch(_rect(gc, gr, "#009E73", 0.25))
    return ax


def _rect(col: float, row: float, color: str, alpha: float):
    from matplotlib.patches import Rectangle

    return Rectangle((col - 0.5, row - 0.5), 1, 1, color=color, alpha=alpha, lw=0)


def draw_policy(ax, probs, goal: int | None = None, start: int | None = 0):
    r"""Draw a policy on the grid: in each cell an arrow per action, its length :math:`\propto \pi(a \mid s)`.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    probs : array_like, shape (S, 4)
        :math:`\pi(a \mid s)`; a deterministic policy may be given as one-hot rows.
    """
    probs = np.asarray(probs, float)
    size = _size(probs.shape[0])
    goal = size * size - 1 if goal is None else goal
    draw_grid(ax, size, goal, start)
    for s in range(size * size):
        if s == goal:
            continue
        row, col = coords(s, size)
        for a, (dr, dc) in enumerate(MOVES):
            length = 0.42 * probs[s, a]
            if length > 0.02:
                ax.arrow(col, row, dc * length, dr * length, width=0.03, head_width=0.12,
                         head_length=min(0.1, length), length_includes_head=True, color="#0072B2")
    return ax


def draw_values(ax, values, goal: int | None = None, start: int | None = 0, fmt: str = "{:.2f}"):
    """Draw a value per cell as a color and a number; returns the image for a color bar."""
    values = np.asarray(values, float)
    size = _size(values.shape[0])
    image = ax.imshow(values.reshape(size, size), cmap="viridis")
    draw_grid(ax, size, goal, start, labels=False)
    lo, hi = values.min(), values.max()
    for s in range(size * size):
        row, col = coords(s, size)
        light = (values[s] - lo) < 0.6 * (hi - lo + 1e-12)
        ax.text(col, row, fmt.format(values[s]), ha="center", va="center", fontsize=9,
                color="white" if light else "black")
    return image


def draw_kernel(ax, mdp: FiniteMDP, state: int, action: int, start: int | None = None):
    r"""Draw :math:`P(\cdot \mid s, a)` on the grid: each reachable cell shaded and labelled with its probability."""
    size = _size(mdp.n_states)
    row0, col0 = coords(state, size)
    draw_grid(ax, size, goal=int(np.flatnonzero(mdp.absorbing)[0]) if mdp.absorbing.any() else None,
              start=start, labels=False)
    for s_next in np.flatnonzero(mdp.P[state, action] > 0):
        prob = mdp.P[state, action, s_next]
        row, col = coords(s_next, size)
        ax.add_patch(_rect(col, row, "#0072B2", 0.15 + 0.6 * prob))
        ax.text(col, row + 0.3, f"{prob:.3g}", ha="center", va="center", fontsize=9)
    dr, dc = MOVES[action]
    ax.arrow(col0, row0, 0.35 * dc, 0.35 * dr, width=0.04, head_width=0.15,
             length_includes_head=True, color="#D55E00")
    ax.plot(col0, row0, "o", color="#D55E00")
    return ax
