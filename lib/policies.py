r"""Policy parameterizations :math:`\pi_\theta(a \mid s)` and their score functions.

Each policy object holds only the structure (numbers of states and actions, the
network's size); the parameters :math:`\theta` are an array passed to every method,
so that a policy is a family :math:`\{\pi_\theta\}` and gradients are plain arrays of
the same shape as :math:`\theta`.

Every policy provides what :class:`Policy` lists: ``shape``, ``init``, ``log_prob``,
``grad_log_prob``, ``weighted_grad_log_prob`` (the form of every REINFORCE estimator),
``sample``, ``sampler`` (the same draws with :math:`\theta` fixed, for a rollout) and
``project`` (the identity for an unconstrained :math:`\theta`). The discrete policies are
:class:`TabularPolicy`: they also give ``probs(theta)``, the whole table
:math:`\pi_\theta(a \mid s)` of shape ``(S, A)``, and ``weighted_grad_prob``, what the exact
policy gradient needs.

Softmax probabilities are computed as :math:`\log \pi = z - \operatorname{logsumexp}(z)`,
so logits of any finite size give no overflow.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Protocol

import numpy as np

from ._checks import as_float_array, check_distribution, check_generator, check_indices, check_integer

__all__ = [
    "Policy",
    "TabularPolicy",
    "Sampler",
    "DirectPolicy",
    "SoftmaxPolicy",
    "NeuralSoftmaxPolicy",
    "GaussianPolicy",
    "log_softmax",
    "softmax",
]


class Sampler(Protocol):
    """``draw(states, rng)``: a policy's :meth:`~Policy.sample` with :math:`\\theta` fixed (:meth:`Policy.sampler`)."""

    def __call__(self, states: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """One action per state, drawn with ``rng``; nothing is checked."""
        ...


class Policy(Protocol):
    r"""What the samplers, the estimators and the training loop need of a policy family :math:`\{\pi_\theta\}`.

    A policy holds only its structure; :math:`\theta` is an array passed to every method.
    ``states`` and ``actions`` are batches of ``m`` of them: indices of shape ``(m,)`` for a
    discrete policy, vectors of shape ``(m, k)`` and ``(m, m_a)`` for a continuous one.
    """

    @property
    def shape(self) -> tuple[int, ...]:
        r"""The shape of :math:`\theta`."""
        ...

    def init(self, rng: np.random.Generator) -> np.ndarray:
        r"""An initial :math:`\theta`, of shape :attr:`shape`."""
        ...

    def log_prob(self, theta, states, actions) -> np.ndarray:
        r""":math:`\log \pi_\theta(a_j \mid s_j)`, shape ``(m,)`` (log-densities for continuous actions)."""
        ...

    def grad_log_prob(self, theta, states, actions) -> np.ndarray:
        r"""The scores :math:`\nabla_\theta \log \pi_\theta(a_j \mid s_j)`, shape ``(m, *shape)``."""
        ...

    def weighted_grad_log_prob(self, theta, states, actions, weights) -> np.ndarray:
        r""":math:`\sum_j w_j \nabla_\theta \log \pi_\theta(a_j \mid s_j)`, shape :attr:`shape`.

        Every REINFORCE estimator has this form; it is computed without the scores one by one.
        """
        ...

    def sample(self, theta, states, rng: np.random.Generator) -> np.ndarray:
        r"""One action :math:`a_j \sim \pi_\theta(\cdot \mid s_j)` per state, checking every argument."""
        ...

    def sampler(self, theta, states) -> Sampler:
        r"""``draw(states, rng)``: :meth:`sample` with :math:`\theta` fixed, as a rollout calls it at every step.

        ``theta`` and a first batch of ``states`` are checked here, once; ``draw`` then checks
        nothing, so it must be given states of that kind and a generator. It makes exactly the
        draws :meth:`sample` makes.
        """
        ...

    def project(self, theta) -> np.ndarray:
        r"""The nearest admissible :math:`\theta`, applied after every gradient step.

        The identity for a policy whose every finite :math:`\theta` is admissible.
        """
        ...


class TabularPolicy(Policy, Protocol):
    r"""A :class:`Policy` on :math:`|S|` states and :math:`|A|` actions, with its table :math:`\pi_\theta(a \mid s)`.

    What :mod:`lib.mdp` (sampling, Fact 1, exact returns) and
    :func:`~lib.gradients.exact_policy_gradient` need.
    """

    @property
    def n_states(self) -> int:
        """Number of states :math:`|S|`."""
        ...

    @property
    def n_actions(self) -> int:
        """Number of actions :math:`|A|`."""
        ...

    def probs(self, theta) -> np.ndarray:
        r"""The table :math:`\pi_\theta(a \mid s)`, shape ``(S, A)``."""
        ...

    def weighted_grad_prob(self, theta, weights) -> np.ndarray:
        r""":math:`\sum_{s,a} w_{s,a} \nabla_\theta \pi_\theta(a \mid s)`, shape :attr:`shape`.

        ``weights`` has shape ``(S, A)``; the exact policy gradient is this sum with the weights
        :math:`w = d \odot Q`.
        """
        ...


def log_softmax(z: np.ndarray, axis: int = -1) -> np.ndarray:
    r""":math:`\log \operatorname{softmax}(z) = z - \max z - \log \sum e^{z - \max z}`, stable for large :math:`|z|`."""
    shifted = z - np.max(z, axis=axis, keepdims=True)
    return shifted - np.log(np.sum(np.exp(shifted), axis=axis, keepdims=True))


def softmax(z: np.ndarray, axis: int = -1) -> np.ndarray:
    r""":math:`\operatorname{softmax}(z)_a = e^{z_a} / \sum_{a'} e^{z_{a'}}`, computed through :func:`log_softmax`."""
    return np.exp(log_softmax(z, axis=axis))


def _theta(theta, shape: tuple) -> np.ndarray:
    return as_float_array(theta, "theta", shape=shape)


def _indices(values, name: str, upper: int) -> np.ndarray:
    return check_indices(values, name, upper, 1).astype(np.intp)


def _pair(policy, states, actions) -> tuple[np.ndarray, np.ndarray]:
    s = _indices(states, "states", policy.n_states)
    a = _indices(actions, "actions", policy.n_actions)
    if s.shape != a.shape:
        raise ValueError(f"states and actions must have the same length, got {s.shape} and {a.shape}")
    return s, a


def _weights(weights, m: int) -> np.ndarray:
    return as_float_array(weights, "weights", shape=(m,))


def _sample_table(pi: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    u = check_generator(rng).random(pi.shape[0])
    cdf = np.cumsum(pi, axis=1)
    return (u[:, None] >= cdf / cdf[:, -1:]).sum(axis=1)


def _table_sampler(policy: TabularPolicy, theta, states) -> Sampler:
    """:meth:`Policy.sampler` of a discrete policy: the table :math:`\\pi_\\theta` computed once."""
    pi = policy.probs(theta)
    _indices(states, "states", policy.n_states)

    def draw(states: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return _sample_table(pi[states], rng)

    return draw


def _grad_prob_by_scores(policy: TabularPolicy, theta, weights) -> np.ndarray:
    r""":math:`\sum_{s,a} w_{s,a} \nabla_\theta \pi_\theta(a \mid s)`, as
    :math:`\sum_{s,a} w_{s,a} \pi_\theta(a \mid s) \nabla_\theta \log \pi_\theta(a \mid s)`.

    Over the pairs with :math:`\pi_\theta(a \mid s) > 0` (the others have :math:`\nabla_\theta \pi = 0`
    for a softmax, whose probabilities are never 0 unless they underflow).
    """
    pi = policy.probs(theta)
    w = as_float_array(weights, "weights", shape=pi.shape)
    s, a = np.nonzero(pi > 0)
    return policy.weighted_grad_log_prob(theta, s, a, (pi * w)[s, a])


class _Unconstrained:
    """Policies that admit every finite parameter and compute the gradient of the probabilities from the scores."""

    def project(self, theta) -> np.ndarray:
        """The identity: every finite :math:`\\theta` of the right shape is admissible."""
        return _theta(theta, self.shape)

    def weighted_grad_prob(self, theta, weights) -> np.ndarray:
        r""":math:`\sum_{s,a} w_{s,a} \nabla_\theta \pi_\theta(a \mid s)`, shape :attr:`shape`, through the scores.

        :math:`\nabla_\theta \pi_\theta = \pi_\theta \nabla_\theta \log \pi_\theta`, summed by
        :meth:`weighted_grad_log_prob` with the weights :math:`w_{s,a} \pi_\theta(a \mid s)`.
        """
        return _grad_prob_by_scores(self, theta, weights)


@dataclass(frozen=True)
class _Tabular:
    n_states: int
    n_actions: int

    def __post_init__(self) -> None:
        check_integer(self.n_states, "n_states", minimum=1)
        check_integer(self.n_actions, "n_actions", minimum=1)

    @property
    def shape(self) -> tuple[int, int]:
        """The shape ``(S, A)`` of :math:`\\theta`."""
        return (self.n_states, self.n_actions)

    def log_prob(self, theta, states, actions) -> np.ndarray:
        """:math:`\\log \\pi_\\theta(a_j \\mid s_j)`, shape ``(m,)``."""
        s, a = _pair(self, states, actions)
        with np.errstate(divide="ignore"):
            return np.log(self.probs(theta)[s, a])

    def sample(self, theta, states, rng: np.random.Generator) -> np.ndarray:
        """One action :math:`a_j \\sim \\pi_\\theta(\\cdot \\mid s_j)` per state, shape ``(m,)``."""
        s = _indices(states, "states", self.n_states)
        return _sample_table(self.probs(theta)[s], rng)

    def sampler(self, theta, states) -> Sampler:
        """``draw(states, rng)``: :meth:`sample` with the table :math:`\\pi_\\theta` computed once; unchecked."""
        return _table_sampler(self, theta, states)

@dataclass(frozen=True)
class DirectPolicy(_Tabular):
    r"""The direct parameterization :math:`\pi_\theta(a \mid s) = \theta_{s,a}`.

    :math:`\theta \in \mathbb R^{|S| \times |A|}` with :math:`\theta_{s,a} \ge 0` and
    :math:`\sum_a \theta_{s,a} = 1` for every :math:`s`. Treating the entries as
    free coordinates, the score is

    .. math:: \frac{\partial}{\partial \theta_{s',a'}} \log \pi_\theta(a \mid s)
              = \frac{[s' = s][a' = a]}{\theta_{s,a}} .

    Parameters
    ----------
    n_states, n_actions : int
        :math:`|S|` and :math:`|A|`.

    Notes
    -----
    The coordinates :math:`\theta_{s,a}` are not free: only directions whose rows sum
    to zero stay on the simplex. Gradients here are taken in the ambient coordinates, and
    because :math:`\sum_a \nabla_\theta \pi_\theta(a \mid s) \ne 0` the score does not average
    to zero. So the estimators of :mod:`lib.gradients` agree with
    :func:`~lib.gradients.exact_policy_gradient` only up to a constant in each row, which
    changes no derivative along the simplex and no projected gradient step.
    """

    def init(self, rng: np.random.Generator) -> np.ndarray:
        """Rows drawn uniformly from the probability simplex (Dirichlet(1, …, 1))."""
        return check_generator(rng).dirichlet(np.ones(self.n_actions), size=self.n_states)

    def probs(self, theta) -> np.ndarray:
        """The table :math:`\\pi_\\theta(a \\mid s) = \\theta_{s,a}`, shape ``(S, A)``."""
        theta = _theta(theta, self.shape)
        check_distribution(theta, "theta", message="theta of a DirectPolicy must be >= 0 with every row summing to 1")
        return theta

    def weighted_grad_log_prob(self, theta, states, actions, weights) -> np.ndarray:
        """:math:`\\sum_j w_j\\, e_{s_j a_j} / \\theta_{s_j a_j}`, shape ``(S, A)``."""
        pi = self.probs(theta)
        s, a = _pair(self, states, actions)
        w = _weights(weights, s.size)
        if np.any(pi[s, a] == 0):
            raise ValueError("an action of probability 0 under theta has no score (log pi = -inf)")
        out = np.zeros(self.shape)
        np.add.at(out, (s, a), w / pi[s, a])
        return out

    def project(self, theta) -> np.ndarray:
        r"""Euclidean projection of every row of ``theta`` onto the probability simplex.

        Gradient ascent leaves the simplex; projecting after each step keeps
        :math:`\theta` a valid direct policy (the sort-based algorithm of Held, Wolfe
        and Crowder).
        """
        theta = _theta(theta, self.shape)
        u = -np.sort(-theta, axis=1)
        css = np.cumsum(u, axis=1) - 1.0
        k = np.arange(1, self.n_actions + 1)
        rho = np.sum(u - css / k > 0, axis=1)
        tau = css[np.arange(self.n_states), rho - 1] / rho
        return np.maximum(theta - tau[:, None], 0.0)

    def weighted_grad_prob(self, theta, weights) -> np.ndarray:
        """:math:`\\sum_{s,a} w_{s,a} \\nabla_\\theta \\pi_\\theta(a \\mid s) = w`.

        Shape ``(S, A)``; no division, so zero probabilities are fine.
        """
        self.probs(theta)
        return as_float_array(weights, "weights", shape=self.shape).copy()

    def grad_log_prob(self, theta, states, actions) -> np.ndarray:
        """The scores :math:`e_{s_j a_j} / \\theta_{s_j a_j}`, shape ``(m, S, A)``."""
        pi = self.probs(theta)
        s, a = _pair(self, states, actions)
        if np.any(pi[s, a] == 0):
            raise ValueError("an action of probability 0 under theta has no score (log pi = -inf)")
        out = np.zeros((s.size, *self.shape))
        out[np.arange(s.size), s, a] = 1.0 / pi[s, a]
        return out


@dataclass(frozen=True)
class SoftmaxPolicy(_Unconstrained, _Tabular):
    r"""The tabular softmax :math:`\pi_\theta(a \mid s) = e^{\theta_{s,a}} / \sum_{a'} e^{\theta_{s,a'}}`.

    :math:`\theta \in \mathbb R^{|S| \times |A|}` is unconstrained. The score is

    .. math:: \frac{\partial}{\partial \theta_{s',a'}} \log \pi_\theta(a \mid s)
              = [s' = s]\,\big([a' = a] - \pi_\theta(a' \mid s)\big).

    Parameters
    ----------
    n_states, n_actions : int
        :math:`|S|` and :math:`|A|`.
    """

    def init(self, rng: np.random.Generator, scale: float = 0.0) -> np.ndarray:
        """Logits :math:`\\theta_{s,a} \\sim \\mathcal N(0, \\text{scale}^2)`; ``scale=0`` gives the uniform policy."""
        return scale * check_generator(rng).standard_normal(self.shape)

    def probs(self, theta) -> np.ndarray:
        """The table :math:`\\pi_\\theta(a \\mid s)`, shape ``(S, A)``."""
        return softmax(_theta(theta, self.shape), axis=1)

    def log_prob(self, theta, states, actions) -> np.ndarray:
        r"""The log-probabilities :math:`\log \pi_\theta(a_j \mid s_j)`, shape ``(m,)``.

        :math:`\log \pi_\theta(a \mid s) = \theta_{s,a} - \log \sum_{a'} e^{\theta_{s,a'}}`, computed as
        :func:`log_softmax`, so large logits do not overflow.
        """
        s, a = _pair(self, states, actions)
        return log_softmax(_theta(theta, self.shape), axis=1)[s, a]

    def weighted_grad_log_prob(self, theta, states, actions, weights) -> np.ndarray:
        r"""The weighted score sum :math:`G - \operatorname{diag}(G \mathbf 1)\,\pi_\theta`, shape ``(S, A)``.

        Here :math:`G_{s,a} = \sum_{j : (s_j, a_j) = (s, a)} w_j` collects the weights per table entry.
        """
        pi = self.probs(theta)
        s, a = _pair(self, states, actions)
        w = _weights(weights, s.size)
        G = np.bincount(s * self.n_actions + a, weights=w, minlength=pi.size).reshape(self.shape)
        return G - G.sum(axis=1, keepdims=True) * pi

    def weighted_grad_prob(self, theta, weights) -> np.ndarray:
        r""":math:`\sum_{s,a} w_{s,a} \nabla_\theta \pi_\theta(a \mid s)`, shape ``(S, A)``.

        It is :math:`G - \operatorname{diag}(G \mathbf 1)\,\pi_\theta` with :math:`G = \pi_\theta \odot w`
        (0 where :math:`\pi_\theta(a \mid s)` underflows to 0): the weighted score sum of
        :meth:`weighted_grad_log_prob` with the weight :math:`w_{s,a} \pi_\theta(a \mid s)` on each pair,
        without listing the pairs.
        """
        pi = self.probs(theta)
        w = as_float_array(weights, "weights", shape=pi.shape)
        G = np.where(pi > 0, pi * w, 0.0) + 0.0
        return G - G.sum(axis=1, keepdims=True) * pi

    def grad_log_prob(self, theta, states, actions) -> np.ndarray:
        """The scores :math:`e_{s_j} (e_{a_j} - \\pi_\\theta(\\cdot \\mid s_j))^\\top`, shape ``(m, S, A)``."""
        pi = self.probs(theta)
        s, a = _pair(self, states, actions)
        rows = np.arange(s.size)
        out = np.zeros((s.size, *self.shape))
        out[rows, s] = -pi[s]
        out[rows, s, a] += 1.0
        return out


@dataclass(frozen=True, eq=False)
class NeuralSoftmaxPolicy(_Unconstrained):
    r"""Neural softmax :math:`\pi_\theta(a \mid s) = e^{f_\theta(s,a)} / \sum_{a'} e^{f_\theta(s,a')}`.

    :math:`f_\theta(s, \cdot) = W_2 \tanh(W_1 x_s + b_1) + b_2`, a one-hidden-layer
    network of the state's features :math:`x_s \in \mathbb R^k`, with
    :math:`W_1 \in \mathbb R^{h \times k}`, :math:`b_1 \in \mathbb R^h`,
    :math:`W_2 \in \mathbb R^{|A| \times h}`, :math:`b_2 \in \mathbb R^{|A|}`, stored
    flat in that order in :math:`\theta \in \mathbb R^d`, :math:`d = hk + h + |A|h + |A|`.
    The score is obtained by backpropagation: with :math:`h_s = \tanh(W_1 x_s + b_1)`
    and :math:`\delta = e_a - \pi_\theta(\cdot \mid s)`,

    .. math::

        \nabla_{W_2} = \delta h_s^\top,\quad \nabla_{b_2} = \delta,\quad
        \nabla_{b_1} = (W_2^\top \delta) \odot (1 - h_s^2),\quad
        \nabla_{W_1} = \nabla_{b_1} x_s^\top .

    Parameters
    ----------
    features : array_like, shape (S, k)
        The feature vector :math:`x_s` of every state (one-hot rows give a network
        over table entries; coordinates give a network that generalizes).
    n_actions : int
        :math:`|A|`.
    hidden : int
        Width :math:`h` of the hidden layer.
    """

    features: np.ndarray
    n_actions: int
    hidden: int = 16

    def __post_init__(self) -> None:
        x = as_float_array(self.features, "features")
        if x.ndim != 2 or x.shape[0] == 0:
            raise ValueError(f"features must have shape (S, k), got {x.shape}")
        x.setflags(write=False)
        object.__setattr__(self, "features", x)
        check_integer(self.n_actions, "n_actions", minimum=1)
        check_integer(self.hidden, "hidden", minimum=1)

    @property
    def n_states(self) -> int:
        """Number of states :math:`|S|`, the rows of ``features``."""
        return self.features.shape[0]

    @property
    def shape(self) -> tuple[int]:
        """The shape ``(d,)`` of :math:`\\theta`."""
        k, h, n_a = self.features.shape[1], self.hidden, self.n_actions
        return (h * k + h + n_a * h + n_a,)

    def unpack(self, theta) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Split :math:`\\theta` into :math:`(W_1, b_1, W_2, b_2)`."""
        theta = _theta(theta, self.shape)
        k, h, n_a = self.features.shape[1], self.hidden, self.n_actions
        i = np.cumsum([h * k, h, n_a * h])
        W1, b1, W2, b2 = np.split(theta, i)
        return W1.reshape(h, k), b1, W2.reshape(n_a, h), b2

    def init(self, rng: np.random.Generator) -> np.ndarray:
        """Glorot-scaled first layer, zero output layer (so the initial policy is uniform)."""
        rng = check_generator(rng)
        k, h = self.features.shape[1], self.hidden
        W1 = rng.standard_normal((h, k)) * np.sqrt(2.0 / (h + k))
        return np.concatenate([W1.ravel(), np.zeros(h + self.n_actions * h + self.n_actions)])

    def _forward(self, theta, states: np.ndarray):
        W1, b1, W2, b2 = self.unpack(theta)
        x = self.features[states]
        hid = np.tanh(x @ W1.T + b1)
        return x, hid, hid @ W2.T + b2

    def logits(self, theta, states=None) -> np.ndarray:
        """:math:`f_\\theta(s, a)` for the given states (all states by default), shape ``(m, A)``."""
        s = np.arange(self.n_states) if states is None else _indices(states, "states", self.n_states)
        return self._forward(theta, s)[2]

    def probs(self, theta) -> np.ndarray:
        """The table :math:`\\pi_\\theta(a \\mid s)`, shape ``(S, A)``."""
        return softmax(self.logits(theta), axis=1)

    def log_prob(self, theta, states, actions) -> np.ndarray:
        r"""The log-probabilities :math:`\log \pi_\theta(a_j \mid s_j)`, shape ``(m,)``.

        :math:`\log \pi_\theta(a \mid s) = f_\theta(s, a) - \log \sum_{a'} e^{f_\theta(s, a')}`, by :func:`log_softmax`.
        """
        s, a = _pair(self, states, actions)
        return log_softmax(self.logits(theta, s), axis=1)[np.arange(s.size), a]

    def sample(self, theta, states, rng: np.random.Generator) -> np.ndarray:
        r"""One action :math:`a_j \sim \pi_\theta(\cdot \mid s_j)` per state, shape ``(m,)``."""
        s = _indices(states, "states", self.n_states)
        return _sample_table(self.probs(theta)[s], rng)

    def sampler(self, theta, states) -> Sampler:
        """``draw(states, rng)``: :meth:`sample` with the table :math:`\\pi_\\theta` computed once; unchecked."""
        return _table_sampler(self, theta, states)

    def _backward(self, theta, s: np.ndarray, a: np.ndarray):
        W2 = self.unpack(theta)[2]
        x, hid, z = self._forward(theta, s)
        delta = -softmax(z, axis=1)
        delta[np.arange(s.size), a] += 1.0
        back = (delta @ W2) * (1.0 - hid**2)
        return x, hid, delta, back

    def grad_log_prob(self, theta, states, actions) -> np.ndarray:
        """The scores :math:`\\nabla_\\theta \\log \\pi_\\theta(a_j \\mid s_j)`, shape ``(m, d)``."""
        s, a = _pair(self, states, actions)
        x, hid, delta, back = self._backward(theta, s, a)
        m = s.size
        return np.concatenate(
            [
                (back[:, :, None] * x[:, None, :]).reshape(m, back.shape[1] * x.shape[1]),
                back,
                (delta[:, :, None] * hid[:, None, :]).reshape(m, delta.shape[1] * hid.shape[1]),
                delta,
            ],
            axis=1,
        )

    def weighted_grad_log_prob(self, theta, states, actions, weights) -> np.ndarray:
        """:math:`\\sum_j w_j \\nabla_\\theta \\log \\pi_\\theta(a_j \\mid s_j)`, shape ``(d,)``.

        One batched backward pass, without forming the scores one by one.
        """
        s, a = _pair(self, states, actions)
        w = _weights(weights, s.size)
        x, hid, delta, back = self._backward(theta, s, a)
        wb, wd = back * w[:, None], delta * w[:, None]
        return np.concatenate([(wb.T @ x).ravel(), wb.sum(0), (wd.T @ hid).ravel(), wd.sum(0)])


def _gaussian_mean_unchecked(W: np.ndarray, b: np.ndarray, states: np.ndarray) -> np.ndarray:
    r"""The means :math:`\mu_j = W s_j + b`, shape ``(n, m)``, of ``states`` (n, k), without argument checks."""
    return states @ W.T + b


def _gaussian_sample_unchecked(
    W: np.ndarray, b: np.ndarray, std: np.ndarray, states: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    r"""Draw :math:`a_j = W s_j + b + \sigma \odot \xi_j`, :math:`\xi_j \sim \mathcal N(0, I)`, without argument checks.

    Parameters
    ----------
    W : numpy.ndarray, shape (m, k)
    b, std : numpy.ndarray, shape (m,)
        The offset :math:`b` and the standard deviations :math:`\sigma = e^{\ell}`.
    states : numpy.ndarray, shape (n, k)
    rng : numpy.random.Generator
        Gives the :math:`\xi_j` in one ``standard_normal`` call of shape ``(n, m)``.

    Returns
    -------
    numpy.ndarray, shape (n, m)
    """
    mu = _gaussian_mean_unchecked(W, b, states)
    return mu + std * rng.standard_normal(mu.shape)


def _gaussian_state_std_sample_unchecked(
    W: np.ndarray, b: np.ndarray, c: np.ndarray, L: np.ndarray, states: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    r""":func:`_gaussian_sample_unchecked` with the state-dependent spread :math:`\sigma(s_j) = e^{c + L s_j}`.

    ``c`` has shape (m,) and ``L`` shape (m, k); the draws are the same ``standard_normal`` call.
    """
    return _gaussian_sample_unchecked(W, b, np.exp(c + states @ L.T), states, rng)


@dataclass(frozen=True)
class GaussianPolicy:
    r"""Gaussian policy :math:`\pi_\theta(\cdot \mid s) = \mathcal N(\mu_\theta(s), \Sigma_\theta(s))`, actions in R^m.

    Linear mean :math:`\mu_\theta(s) = W s + b` and a learned diagonal covariance
    :math:`\Sigma_\theta(s) = \operatorname{diag}(e^{2\ell_\theta(s)})` with log standard deviations
    :math:`\ell_\theta(s) = c` (the default: the same spread in every state) or, with
    ``state_dependent_std=True``, :math:`\ell_\theta(s) = c + L s`. The parameter is flat,
    :math:`\theta = (W, b, c)` or :math:`(W, b, c, L)`, with :math:`W, L \in \mathbb R^{m \times k}` and
    :math:`b, c \in \mathbb R^m`. With :math:`z = (a - \mu_\theta(s)) \odot e^{-\ell_\theta(s)}`,

    .. math::

        \log \pi_\theta(a \mid s) = -\tfrac12 \lVert z \rVert^2 - \textstyle\sum_i \ell_{\theta,i}(s)
        - \tfrac m2 \log 2\pi,

        \nabla_b = z \odot e^{-\ell_\theta(s)},\quad \nabla_W = \nabla_b\, s^\top,\quad
        \nabla_c = z \odot z - 1,\quad \nabla_L = \nabla_c\, s^\top .

    Parameters
    ----------
    state_dim : int
        :math:`k`, the length of a state vector.
    action_dim : int
        :math:`m`, the length of an action vector.
    state_dependent_std : bool
        Learn the gain :math:`L` of the log standard deviations on the state as well.
    """

    state_dim: int
    action_dim: int = 1
    state_dependent_std: bool = False

    def __post_init__(self) -> None:
        check_integer(self.state_dim, "state_dim", minimum=1)
        check_integer(self.action_dim, "action_dim", minimum=1)
        if not isinstance(self.state_dependent_std, bool):
            raise TypeError(f"state_dependent_std must be True or False, got {self.state_dependent_std!r}")

    @property
    def shape(self) -> tuple[int]:
        """The shape ``(m k + 2 m,)`` of :math:`\\theta`, or ``(2 m k + 2 m,)`` with a state-dependent spread."""
        m, k = self.action_dim, self.state_dim
        return (m * k * (1 + self.state_dependent_std) + 2 * m,)

    def unpack(self, theta) -> tuple[np.ndarray, ...]:
        """Split :math:`\\theta` into :math:`(W, b, c)`, or :math:`(W, b, c, L)` with a state-dependent spread."""
        theta = _theta(theta, self.shape)
        m, k = self.action_dim, self.state_dim
        W, b, c, L = np.split(theta, [m * k, m * k + m, m * k + 2 * m])
        if self.state_dependent_std:
            return W.reshape(m, k), b, c, L.reshape(m, k)
        return W.reshape(m, k), b, c

    def pack(self, W, b, log_std, log_std_gain=None) -> np.ndarray:
        """Join :math:`(W, b, c)`, and with a state-dependent spread the gain :math:`L`, into :math:`\\theta`."""
        m, k = self.action_dim, self.state_dim
        parts = [
            as_float_array(W, "W", shape=(m, k)).ravel(),
            as_float_array(b, "b", shape=(m,)),
            as_float_array(log_std, "log_std", shape=(m,)),
        ]
        if self.state_dependent_std:
            if log_std_gain is None:
                raise ValueError(f"log_std_gain, the gain L of shape {(m, k)}, is needed with state_dependent_std=True")
            parts.append(as_float_array(log_std_gain, "log_std_gain", shape=(m, k)).ravel())
        elif log_std_gain is not None:
            raise ValueError("log_std_gain is only a parameter of a GaussianPolicy with state_dependent_std=True")
        return np.concatenate(parts)

    def init(self, rng: np.random.Generator, log_std: float = 0.0) -> np.ndarray:
        """Zero mean map, :math:`c = ` ``log_std`` and :math:`L = 0`; ``rng`` is accepted for a uniform interface."""
        check_generator(rng)
        m, k = self.action_dim, self.state_dim
        gain = np.zeros((m, k)) if self.state_dependent_std else None
        return self.pack(np.zeros((m, k)), np.zeros(m), np.full(m, float(log_std)), gain)

    def _states(self, states) -> np.ndarray:
        return as_float_array(states, "states", shape=(None, self.state_dim))

    def _actions(self, actions, m: int) -> np.ndarray:
        return as_float_array(actions, "actions", shape=(m, self.action_dim))

    def _spread(self, theta, states) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(W, b, s, ell)`` with ``ell`` the log standard deviations, shape (m,) or, state-dependent, (n, m)."""
        W, b, c, *L = self.unpack(theta)
        s = self._states(states)
        return W, b, s, (c + s @ L[0].T if L else c)

    def mean(self, theta, states) -> np.ndarray:
        """:math:`\\mu_\\theta(s_j) = W s_j + b`, shape ``(n, action_dim)``."""
        W, b, *_ = self.unpack(theta)
        return _gaussian_mean_unchecked(W, b, self._states(states))

    def std(self, theta, states) -> np.ndarray:
        """The standard deviations :math:`e^{\\ell_\\theta(s_j)}`, shape ``(n, action_dim)``."""
        _, _, s, ell = self._spread(theta, states)
        return np.broadcast_to(np.exp(ell), (s.shape[0], self.action_dim)).copy()

    def _z(self, theta, states, actions):
        W, b, s, ell = self._spread(theta, states)
        a = self._actions(actions, s.shape[0])
        return s, (a - _gaussian_mean_unchecked(W, b, s)) * np.exp(-ell), ell

    def log_prob(self, theta, states, actions) -> np.ndarray:
        r"""The log-densities :math:`\log \pi_\theta(a_j \mid s_j)`, shape ``(n,)``.

        :math:`\log \pi_\theta(a \mid s) = -\tfrac12 \lVert z \rVert^2 - \sum_i \ell_{\theta,i}(s)
        - \tfrac m2 \log 2\pi` with :math:`z = (a - \mu_\theta(s)) \odot e^{-\ell_\theta(s)}`.
        """
        _, z, ell = self._z(theta, states, actions)
        log_det = ell.sum(axis=-1)
        return -0.5 * np.sum(z**2, axis=1) - log_det - 0.5 * self.action_dim * np.log(2 * np.pi)

    def grad_log_prob(self, theta, states, actions) -> np.ndarray:
        """The scores, shape ``(n, d)``."""
        s, z, ell = self._z(theta, states, actions)
        n, mk = s.shape[0], self.action_dim * self.state_dim
        g_b = z * np.exp(-ell)
        g_c = z**2 - 1.0
        blocks = [(g_b[:, :, None] * s[:, None, :]).reshape(n, mk), g_b, g_c]
        if self.state_dependent_std:
            blocks.append((g_c[:, :, None] * s[:, None, :]).reshape(n, mk))
        return np.concatenate(blocks, axis=1)

    def weighted_grad_log_prob(self, theta, states, actions, weights) -> np.ndarray:
        r""":math:`\sum_j w_j \nabla_\theta \log \pi_\theta(a_j \mid s_j)`, shape ``(d,)``.

        The weighted sum of the scores of :meth:`grad_log_prob`, without forming them one by one.
        """
        s, z, ell = self._z(theta, states, actions)
        w = _weights(weights, s.shape[0])
        g_b = z * np.exp(-ell) * w[:, None]
        g_c = (z**2 - 1.0) * w[:, None]
        blocks = [(g_b.T @ s).ravel(), g_b.sum(0), g_c.sum(0)]
        if self.state_dependent_std:
            blocks.append((g_c.T @ s).ravel())
        return np.concatenate(blocks)

    def sample(self, theta, states, rng: np.random.Generator) -> np.ndarray:
        """Sample :math:`a_j = \\mu_\\theta(s_j) + e^{\\ell_\\theta(s_j)} \\odot \\xi_j`, shape ``(n, action_dim)``.

        Here :math:`\\xi_j \\sim \\mathcal N(0, I)` are independent.
        """
        W, b, s, ell = self._spread(theta, states)
        return _gaussian_sample_unchecked(W, b, np.exp(ell), s, check_generator(rng))

    def sampler(self, theta, states) -> Sampler:
        """:meth:`sample` with ``theta`` fixed, for a rollout: ``draw(states, rng)``.

        ``theta`` and a first batch of ``states`` are checked here, once; ``draw`` checks
        nothing, so it must be given float states of that shape and a generator. It
        makes the same draws as :meth:`sample`.
        """
        W, b, c, *L = self.unpack(theta)
        self._states(states)
        if L:
            return partial(_gaussian_state_std_sample_unchecked, W, b, c, L[0])
        return partial(_gaussian_sample_unchecked, W, b, np.exp(c))

    def project(self, theta) -> np.ndarray:
        """The identity: every finite :math:`\\theta` of the right shape is admissible."""
        return _theta(theta, self.shape)
