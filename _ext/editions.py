"""The student edition's launch buttons open the student notebook, not the instructor's.

The student edition (``make book``, staged by :mod:`lib.grading.edition`) sets
``socrl_edition: student``. On its exercise pages the Binder and Colab buttons would open
the repository's ``chapters/exercises/<name>.ipynb``, which holds the solutions; they open
the committed student version ``editions/student/<name>.ipynb`` instead (kept up to date
by ``make student``, and checked by the tests). The download button already gives the
student notebook, since it serves the edition's own source.
"""

from __future__ import annotations

from typing import Any

EXERCISES = "chapters/exercises/"
STUDENT = "editions/student/"


def _retarget(item: Any) -> Any:
    if isinstance(item, dict):
        return {k: (v.replace(EXERCISES, STUDENT) if k == "url" and isinstance(v, str) and
                    ("colab" in v or "binder" in v or "urlpath" in v) else _retarget(v))
                for k, v in item.items()}
    if isinstance(item, list):
        return [_retarget(v) for v in item]
    return item


def _launch_student_notebooks(app, pagename: str, templatename: str, context: dict, doctree) -> None:
    if app.config.socrl_edition != "student" or not pagename.startswith(EXERCISES):
        return
    if "header_buttons" in context:
        context["header_buttons"] = _retarget(context["header_buttons"])


def setup(app):
    app.add_config_value("socrl_edition", "instructor", "html")
    app.connect("html-page-context", _launch_student_notebooks, priority=502)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
