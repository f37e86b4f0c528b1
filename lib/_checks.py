"""Argument validation shared by the modules of :mod:`lib`.

Every public function checks its input up front and raises a :class:`ValueError`
(or :class:`TypeError`) whose message names the argument and the expected form.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = [
    "PROBABILITY_TOLERANCE",
    "as_float_array",
    "as_kernel",
    "check_discount",
    "check_distribution",
    "check_indices",
    "check_generator",
    "check_positive",
    "check_nonnegative",
    "check_probability",
    "check_integer",
]


PROBABILITY_TOLERANCE = 1e-8
"""How far from 1 the entries of a probability vector may sum (tables are rounded)."""


def as_float_array(value, name: str, shape: tuple | None = None, last: int | None = None):
    """Return ``value`` as a finite float64 array, checking its shape.

    Parameters
    ----------
    value : array_like
        The input.
    name : str
        The argument's name, used in error messages.
    shape : tuple of int or None, optional
        The exact shape expected; ``None`` in an entry accepts any length there.
    last : int, optional
        The length expected along the last axis (any leading shape is accepted).
    """
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be an array of real numbers, got {value!r}") from exc
    if shape is not None:
        ok = arr.ndim == len(shape) and all(
            want is None or want == got for want, got in zip(shape, arr.shape, strict=False)
        )
        if not ok:
            want = "(" + ", ".join("n" if w is None else str(w) for w in shape) + ")"
            raise ValueError(f"{name} must have shape {want}, got shape {arr.shape}")
    if last is not None and (arr.ndim == 0 or arr.shape[-1] != last):
        raise ValueError(f"{name} must have length {last} along its last axis, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return arr


def as_linear_quadratic(A, B, Q, R) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r"""Check the matrices of :math:`s_{t+1} = A s_t + B u_t` with cost :math:`s^\top Q s + u^\top R u`.

    Returns ``A`` (n, n), ``B`` (n, m), ``Q`` (n, n) and ``R`` (m, m) as float arrays.
    """
    A = as_float_array(A, "A")
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"A must be square, got shape {A.shape}")
    n = A.shape[0]
    B = as_float_array(B, "B")
    if B.ndim != 2 or B.shape[0] != n:
        raise ValueError(f"B must have shape ({n}, m), got shape {B.shape}")
    m = B.shape[1]
    return A, B, as_float_array(Q, "Q", shape=(n, n)), as_float_array(R, "R", shape=(m, m))


def _real(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    return float(value)


def check_positive(value, name: str) -> float:
    """Return ``value`` as a float after checking that it is finite and > 0."""
    value = _real(value, name)
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a finite number > 0, got {value}")
    return value


def check_nonnegative(value, name: str) -> float:
    """Return ``value`` as a float after checking that it is finite and >= 0."""
    value = _real(value, name)
    if not math.isfinite(value) or value < 0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value}")
    return value


def check_probability(value, name: str) -> float:
    """Return ``value`` as a float after checking that it lies in [0, 1]."""
    value = check_nonnegative(value, name)
    if value > 1:
        raise ValueError(f"{name} must lie in [0, 1], got {value}")
    return value


def check_integer(value, name: str, minimum: int = 0) -> int:
    """Return ``value`` as an int after checking that it is an integer >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__}")
    if value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value}")
    return int(value)


def check_generator(rng, name: str = "rng") -> np.random.Generator:
    """Check that ``rng`` is a :class:`numpy.random.Generator`.

    Every random draw in :mod:`lib` comes from a generator the caller passes in,
    so that results are reproducible from a seed.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(
            f"{name} must be a numpy.random.Generator, e.g. numpy.random.default_rng(0); "
            f"got {type(rng).__name__}"
        )
    return rng


def check_discount(gamma, name: str = "gamma", allow_one: bool = True) -> float:
    """Return the discount ``gamma`` as a float after checking that it lies in (0, 1] (or (0, 1))."""
    if isinstance(gamma, bool) or not isinstance(gamma, numbers.Real):
        raise TypeError(f"{name} must be a real number in (0, 1], got {gamma!r}")
    gamma = float(gamma)
    if not (0.0 < gamma < 1.0 or (allow_one and gamma == 1.0)):
        raise ValueError(f"{name} must lie in (0, {'1]' if allow_one else '1)'}, got {gamma}")
    return gamma


def check_distribution(p: np.ndarray, name: str, what: str | None = None, message: str | None = None) -> np.ndarray:
    """Check that ``p`` holds probabilities >= 0 whose last axis sums to 1 (within :data:`PROBABILITY_TOLERANCE`).

    ``what`` names a vector of ``p`` in the message, e.g. ``"each row P[s, a, :]"``; ``message``,
    if given, is the whole message of either failure.
    """
    if np.any(p < 0):
        raise ValueError(message or f"{name} must hold probabilities >= 0; found the value {p.min():.3g}")
    sums = np.atleast_1d(p.sum(axis=-1)).ravel()
    gaps = np.abs(sums - 1)
    if gaps.size and gaps.max() > PROBABILITY_TOLERANCE:
        if message:
            raise ValueError(message)
        raise ValueError(
            f"{name} must hold probabilities: {what or name} must sum to 1 (within {PROBABILITY_TOLERANCE:g}); "
            f"one sums to {sums[gaps.argmax()]:.10g}"
        )
    return p


def check_indices(values, name: str, upper: int | None, ndim: int) -> np.ndarray:
    """Check that ``values`` is an integer array of ``ndim`` dimensions with entries in ``0 … upper - 1``.

    ``upper=None`` accepts any entry >= 0. The array is returned with its own integer type.
    """
    arr = np.asarray(values)
    if arr.ndim != ndim or not np.issubdtype(arr.dtype, np.integer):
        shape = "a 1-d integer array" if ndim == 1 else f"an integer array with {ndim} dimensions"
        raise ValueError(f"{name} must be {shape}, got {arr.dtype} with shape {arr.shape}")
    if arr.size and (arr.min() < 0 or (upper is not None and arr.max() >= upper)):
        if upper is None:
            raise ValueError(f"{name} must hold indices >= 0, got the value {arr.min()}")
        raise ValueError(f"{name} must hold indices in 0 … {upper - 1}, got values in {arr.min()} … {arr.max()}")
    return arr


def as_kernel(P, name: str = "P") -> np.ndarray:
    """Return ``P`` as a float64 transition kernel ``P[s, a, s']`` of shape (S, A, S), S, A >= 1.

    Every row ``P[s, a, :]`` must be a probability vector (:func:`check_distribution`).
    """
    P = as_float_array(P, name)
    if P.ndim != 3 or P.shape[0] != P.shape[2] or P.shape[0] == 0 or P.shape[1] == 0:
        raise ValueError(f"{name} must have shape (S, A, S) with S, A >= 1, got shape {P.shape}")
    return check_distribution(P, name, f"each row {name}[s, a, :]")
