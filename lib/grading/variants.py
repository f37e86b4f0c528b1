"""Other answers to the exercises, written as a student would hand them in, for ``validate``.

From an instructor's notebook and its exercise's question definitions this module
writes notebooks that differ from the solution in one respect each:

``single precision``
    A last cell wraps every numeric answer so that it comes back in float32
    (arrays cast with ``astype(float32)``, floats as ``numpy.float32``), correct
    to about 6e-8 relative. A function of one question that calls another
    question's function gets the float32 version, as a student's would. Every
    question must still score full marks: tolerances are set from what an honest
    computation can differ by, not from float64 round-off.
``lists``
    The answers the grader receives come back as nested lists (the shape is
    right); calls between the student's own functions still see arrays.
``wrong answer k`` / ``right answer k``
    The solution cell of every question that has a k-th :attr:`~Question.wrong`
    (or :attr:`~Question.right`) variant is replaced by that variant's source.
    Each substituted wrong answer must score less than full marks, each right
    one full marks.

Each notebook comes with its expectation: question id -> ``"full"`` or ``"less"``.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass

from .spec import Exercise

__all__ = ["Trial", "solution_cells", "replace_solutions", "trials"]

_WRAP = '''import numpy as _socrl_np


def _socrl_convert(value):
    if isinstance(value, _socrl_np.ndarray) and value.dtype.kind == "f":
        return {array}
    if isinstance(value, float | _socrl_np.floating):
        return {scalar}
    if isinstance(value, tuple):
        return tuple(_socrl_convert(v) for v in value)
    if isinstance(value, list):
        return [_socrl_convert(v) for v in value]
    return value


_socrl_depth = [0]


def _socrl_wrap(function):
    def wrapped(*args, **kwargs):
        _socrl_depth[0] += 1
        try:
            out = function(*args, **kwargs)
        finally:
            _socrl_depth[0] -= 1
        return _socrl_convert(out) if {nested} or _socrl_depth[0] == 0 else out
    return wrapped


for _socrl_name in {functions!r}:
    globals()[_socrl_name] = _socrl_wrap(globals()[_socrl_name])
for _socrl_name in {values!r}:
    globals()[_socrl_name] = _socrl_convert(globals()[_socrl_name])
'''

_CONVERSIONS = {
    "single precision": ("value.astype(_socrl_np.float32)", "_socrl_np.float32(value)", True),
    "lists": ("value.tolist()", "float(value)", False),
}
"""How each trial converts an answer, and whether calls between answers convert too."""


@dataclass
class Trial:
    """A notebook to grade and what each of its questions must score."""

    label: str
    notebook: object
    expect: dict[str, str]
    detail: dict[str, str]


def solution_cells(nb) -> dict[str, int]:
    """Question id -> index of its solution cell (``metadata.grading.solution``)."""
    out = {}
    for i, cell in enumerate(nb.cells):
        grading = cell.get("metadata", {}).get("grading", {})
        if cell.cell_type == "code" and grading.get("solution") and "id" in grading:
            out[grading["id"]] = i
    return out


def replace_solutions(nb, sources: Mapping[str, str]):
    """A copy of ``nb`` whose solution cells of the given questions hold the given sources."""
    out = copy.deepcopy(nb)
    cells = solution_cells(out)
    for qid, source in sources.items():
        if qid not in cells:
            raise ValueError(f"the notebook has no solution cell for {qid}")
        out.cells[cells[qid]].source = source
        out.cells[cells[qid]].outputs = []
    return out


def _converted(nb, exercise: Exercise, how: str):
    import nbformat

    numeric = [q for q in exercise.questions if q.answer == "numeric"]
    array, scalar, nested = _CONVERSIONS[how]
    source = _WRAP.format(array=array, scalar=scalar, nested=nested,
                          functions=[q.target for q in numeric if q.kind == "function"],
                          values=[q.target for q in numeric if q.kind == "value"])
    out = copy.deepcopy(nb)
    out.cells.append(nbformat.v4.new_code_cell(source))
    return out, {q.id: "full" for q in exercise.questions}


def trials(nb, exercise: Exercise) -> list[Trial]:
    """Every other answer of ``exercise`` to grade, built from its solution notebook ``nb``."""
    out = []
    for how in _CONVERSIONS:
        notebook, expect = _converted(nb, exercise, how)
        out.append(Trial(how, notebook, expect, {q: how for q in expect}))
    for attr, verdict in (("wrong", "less"), ("right", "full")):
        depth = max((len(getattr(q, attr)) for q in exercise.questions), default=0)
        for k in range(depth):
            chosen = {q.id: getattr(q, attr)[k] for q in exercise.questions
                      if len(getattr(q, attr)) > k}
            notebook = replace_solutions(nb, {qid: v.source for qid, v in chosen.items()})
            out.append(Trial(f"{attr} answer {k + 1}", notebook,
                             {qid: verdict for qid in chosen},
                             {qid: v.name for qid, v in chosen.items()}))
    return out
