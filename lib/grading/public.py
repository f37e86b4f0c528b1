"""The public checks a student's ``check(qid, obj)`` runs: read from the question definitions.

Each question is defined once, with its public and its hidden cases, in the
exercise's definition file (:data:`lib.grading.spec.QUESTIONS`); this module only
finds a question by its id. Definitions are loaded on first use.
"""

from __future__ import annotations

from functools import cache

from .spec import Question, load_exercises

__all__ = ["public_question", "question_ids"]


@cache
def _questions() -> dict[str, Question]:
    return {q.id: q for e in load_exercises().values() for q in e.questions}


def question_ids() -> tuple[str, ...]:
    """The ids of every question of the book, in exercise order."""
    return tuple(_questions())


def public_question(qid: str) -> Question:
    """The question with id ``qid`` (raises KeyError for an unknown id)."""
    return _questions()[qid]
