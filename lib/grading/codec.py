"""Plain-data encoding of the values that cross between a student's kernel and the grader.

Only JSON crosses the boundary: numbers, strings, lists and a few tagged objects.
Nothing is pickled, and the decoder builds nothing but floats, ints, bools,
strings, lists and :class:`numpy.ndarray` of a numeric dtype, so a submission can
hand the grader data and nothing else.

Tagged objects
--------------
``{"__ndarray__": [x, ...], "shape": [n, ...], "dtype": "float64"}``
    A numeric array, flattened in C order.
``{"__float__": "nan" | "inf" | "-inf"}``
    A non-finite float (JSON has none).
``{"__object__": "TypeName", "repr": "..."}``
    A value the encoder could not turn into data; it never equals a reference.
``{"__too_large__": n}``
    A value with more than :data:`MAX_ELEMENTS` numbers.

The encoding half of this module is also executed inside the student's kernel by
the grader's harness (its source is sent there, so the harness does not depend on
anything the submission can reach by import); it must stay free of imports other
than :mod:`json`, :mod:`math` and :mod:`numpy`.
"""

from __future__ import annotations

import json
import math

import numpy as np

__all__ = ["MIME", "MAX_ELEMENTS", "encode", "decode", "decode_input", "run_question"]

MIME = "application/vnd.socrl.grading+json"
"""The MIME type under which the harness publishes the answers of one question."""

MAX_ELEMENTS = 1_000_000
"""Largest number of scalars in one encoded value."""

MAX_DEPTH = 32
"""Deepest nesting of lists accepted by :func:`decode`."""

_DTYPES = ("bool", "int64", "float64")


def _float(x: float):
    if math.isfinite(x):
        return x
    return {"__float__": "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")}


def _count(value, depth: int = 0) -> int:
    if depth > MAX_DEPTH:
        raise ValueError("nested too deeply")
    if isinstance(value, list | tuple):
        return sum(_count(v, depth + 1) for v in value) + 1
    if isinstance(value, np.ndarray):
        return int(value.size)
    return 1


def _array(arr: np.ndarray):
    if arr.dtype.kind == "b":
        dtype = "bool"
    elif arr.dtype.kind in "iu":
        dtype = "int64"
    elif arr.dtype.kind == "f":
        dtype = "float64"
    else:
        try:
            arr = np.asarray(arr, dtype=np.float64)
        except (TypeError, ValueError):
            return {"__object__": f"ndarray[{arr.dtype}]", "repr": repr(arr)[:200]}
        dtype = "float64"
    if arr.size > MAX_ELEMENTS:
        return {"__too_large__": int(arr.size)}
    flat = np.asarray(arr, dtype=dtype).ravel().tolist()
    if dtype == "float64":
        flat = [_float(x) for x in flat]
    return {"__ndarray__": flat, "shape": [int(n) for n in arr.shape], "dtype": dtype}


def encode(value, depth: int = 0):
    """Turn a Python value into JSON-compatible data (kernel side).

    Parameters
    ----------
    value : object
        What a student's function returned: numbers, arrays, lists, tuples,
        dicts with string keys, or objects convertible to float arrays (sympy
        numbers and matrices, for example).

    Returns
    -------
    object
        JSON-compatible data following the tagged format of this module.
    """
    if depth > MAX_DEPTH:
        return {"__object__": "deep", "repr": "nested too deeply"}
    if depth == 0:
        try:
            if _count(value) > MAX_ELEMENTS:
                return {"__too_large__": MAX_ELEMENTS + 1}
        except ValueError:
            return {"__object__": "deep", "repr": "nested too deeply"}
    if value is None or isinstance(value, bool | str):
        return value if not isinstance(value, str) else value[:10_000]
    if isinstance(value, int):
        return value if abs(value) < 2**63 else float(value)
    if isinstance(value, float):
        return _float(value)
    if isinstance(value, np.ndarray):
        return _array(value)
    if isinstance(value, np.generic):
        return encode(value.item(), depth + 1)
    if isinstance(value, list | tuple):
        return [encode(v, depth + 1) for v in value]
    if isinstance(value, dict):
        if all(isinstance(k, str) for k in value):
            return {"__dict__": [[k, encode(v, depth + 1)] for k, v in value.items()]}
        return {"__object__": "dict", "repr": repr(value)[:200]}
    if hasattr(value, "tolist") or hasattr(value, "__array__"):
        try:
            return _array(np.asarray(value, dtype=np.float64))
        except (TypeError, ValueError):
            pass
    try:
        return _float(float(value))
    except (TypeError, ValueError, OverflowError):
        pass
    try:
        text = repr(value)[:200]
    except Exception:  # noqa: BLE001 - a hostile __repr__ must not stop the encoding
        text = "?"
    return {"__object__": type(value).__name__, "repr": text}


def decode(data, depth: int = 0):
    """Rebuild a value from :func:`encode`'s output (grader side), validating it.

    Only floats, ints, bools, strings, ``None``, lists, dicts of those and numeric
    arrays come out. Anything malformed raises :class:`ValueError`.
    """
    if depth > MAX_DEPTH:
        raise ValueError("value nested too deeply")
    if data is None or isinstance(data, bool | str):
        return data
    if isinstance(data, int | float):
        return data
    if isinstance(data, list):
        return [decode(v, depth + 1) for v in data]
    if isinstance(data, dict):
        keys = set(data)
        if keys == {"__float__"}:
            name = data["__float__"]
            if name not in ("nan", "inf", "-inf"):
                raise ValueError(f"unknown float tag {name!r}")
            return float(name)
        if keys == {"__ndarray__", "shape", "dtype"}:
            return _decode_array(data)
        if keys == {"__dict__"}:
            items = data["__dict__"]
            if not isinstance(items, list) or not all(
                isinstance(kv, list) and len(kv) == 2 and isinstance(kv[0], str) for kv in items
            ):
                raise ValueError("malformed dict")
            return {k: decode(v, depth + 1) for k, v in items}
        if keys == {"__object__", "repr"} or keys == {"__too_large__"}:
            return _Opaque(data)
        raise ValueError(f"unknown tagged object with keys {sorted(map(str, keys))}")
    raise ValueError(f"unexpected JSON type {type(data).__name__}")


class _Opaque:
    """A value the kernel could not encode; compares unequal to every reference."""

    def __init__(self, data: dict):
        self.data = data

    def __repr__(self) -> str:
        if "__too_large__" in self.data:
            return f"<a value with more than {MAX_ELEMENTS} numbers>"
        return f"<{self.data['__object__']}: {self.data['repr']}>"


def _decode_array(data: dict) -> np.ndarray:
    flat, shape, dtype = data["__ndarray__"], data["shape"], data["dtype"]
    if dtype not in _DTYPES:
        raise ValueError(f"unsupported dtype {dtype!r}")
    if not isinstance(shape, list) or not all(
        isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape
    ):
        raise ValueError("malformed shape")
    if not isinstance(flat, list) or len(flat) != math.prod(shape) or len(flat) > MAX_ELEMENTS:
        raise ValueError("array data does not match its shape")
    values = []
    for x in flat:
        if isinstance(x, dict):
            values.append(decode(x, MAX_DEPTH))
        elif isinstance(x, bool | int | float):
            values.append(x)
        else:
            raise ValueError("array entries must be numbers")
    return np.array(values, dtype=dtype).reshape(shape)


def decode_input(data):
    """Rebuild a test input sent by the grader (kernel side); arrays become new arrays."""
    if isinstance(data, list):
        return [decode_input(v) for v in data]
    if isinstance(data, dict):
        if "__ndarray__" in data:
            return _decode_array(data)
        if "__float__" in data:
            return float(data["__float__"])
        if "__tuple__" in data:
            return tuple(decode_input(v) for v in data["__tuple__"])
        return {k: decode_input(v) for k, v in data.items()}
    return data


def encode_input(value):
    """Encode a test input on the grader's side (tuples are kept as tuples)."""
    if isinstance(value, tuple):
        return {"__tuple__": [encode_input(v) for v in value]}
    if isinstance(value, list):
        return [encode_input(v) for v in value]
    if isinstance(value, dict):
        return {k: encode_input(v) for k, v in value.items()}
    return encode(value)


def run_question(namespace: dict, request: str, encoders: dict | None = None) -> dict:
    """Call a student's function on the grader's inputs and return the encoded answers.

    Runs in the student's kernel. ``request`` is a JSON string with ``qid``,
    ``target``, ``kind`` (``"function"`` or ``"value"``), optionally ``encoding``
    (a key of ``encoders``, such as ``"symbolic"``; :func:`encode` otherwise) and
    ``cases`` (each with ``args`` and ``kwargs``). Each case gets fresh copies of
    its inputs. An exception in one case is recorded as that case's error and the
    next case runs.

    Returns
    -------
    dict
        ``{"qid": ..., "results": [{"ok": data} | {"error": text}, ...]}``.
    """
    req = json.loads(request)
    encoder = (encoders or {}).get(req.get("encoding"), encode)
    results = []
    target = namespace.get(req["target"], None)
    for case in req["cases"]:
        if req["target"] not in namespace:
            results.append({"error": f"NameError: {req['target']!r} is not defined"})
            continue
        try:
            if req["kind"] == "value":
                value = target
            else:
                if not callable(target):
                    results.append({"error": f"TypeError: {req['target']!r} is not callable"})
                    continue
                args = decode_input(case["args"])
                kwargs = decode_input(case["kwargs"])
                value = target(*args, **kwargs)
            results.append({"ok": encoder(value)})
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # noqa: BLE001 - SystemExit from student code included
            try:
                text = f"{type(exc).__name__}: {exc}"[:500]
            except Exception:  # noqa: BLE001
                text = type(exc).__name__
            results.append({"error": text})
    return {"qid": req["qid"], "results": results}
