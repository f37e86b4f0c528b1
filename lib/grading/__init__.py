"""Exercises with instant feedback, and a grader that compares outside the student's sealed kernel.

``check(qid, obj)`` is what students call under each question (``lib.grading.checks``).
Instructors use ``python -m lib.grading``: ``student`` writes the student version of the
exercise notebooks, ``edition`` stages the book's student edition
(:mod:`lib.grading.edition`), ``grade`` grades submissions, each in a sealed kernel
(:mod:`lib.grading.runner`, :mod:`lib.grading.sandbox`), ``validate`` checks that the
solutions score full marks, the student versions zero and every kept wrong answer less,
and ``gradescope`` builds an autograder bundle (``lib.grading.gradescope``). Each
question is defined once (:mod:`lib.grading.spec`).
"""

from .checks import check

__all__ = ["check"]
