"""The student version of an exercise notebook, made from the instructor's notebook.

The instructor's notebook is the only source. In every code cell the lines from
``### BEGIN SOLUTION`` to ``### END SOLUTION`` (nbgrader's markers) are replaced by
``# YOUR CODE HERE`` and ``raise NotImplementedError()`` at the markers'
indentation; outputs and execution counts are cleared; cells marked
``metadata.grading.student = false`` (demonstrations that need the solutions) are
dropped; the book-only ``{exercise}`` fences become plain Markdown headings so
that the notebook reads well in Jupyter. The check cells stay; the hidden tests
were never in the notebook.
"""

from __future__ import annotations

import copy
import re
from pathlib import Path

import nbformat

__all__ = ["BEGIN", "END", "strip_solutions", "student_notebook", "write_student_versions"]

BEGIN = "### BEGIN SOLUTION"
END = "### END SOLUTION"
_FENCE = re.compile(r"^```\{exercise\}\s*(?P<title>.*?)\n(?P<options>(?::[^\n]*\n)*)(?P<body>.*?)\n```\s*$",
                    re.DOTALL)


def strip_solutions(source: str) -> str:
    """Replace every marked solution block of a cell's source.

    Raises
    ------
    ValueError
        If the markers are unbalanced.
    """
    out, inside = [], False
    for line in source.splitlines():
        stripped = line.strip()
        if stripped == BEGIN:
            if inside:
                raise ValueError(f"nested {BEGIN!r}")
            inside = True
            indent = line[: len(line) - len(line.lstrip())]
            out += [f"{indent}# YOUR CODE HERE", f"{indent}raise NotImplementedError()"]
        elif stripped == END:
            if not inside:
                raise ValueError(f"{END!r} without {BEGIN!r}")
            inside = False
        elif not inside:
            out.append(line)
    if inside:
        raise ValueError(f"{BEGIN!r} without {END!r}")
    return "\n".join(out)


def _plain_markdown(source: str) -> str:
    match = _FENCE.match(source.strip())
    if not match:
        return source
    return f"### Exercise: {match['title'].strip()}\n\n{match['body'].strip()}"


def student_notebook(nb, plain_markdown: bool = True):
    """Return the student version of the instructor notebook ``nb`` (a new object).

    ``plain_markdown=False`` keeps the ``{exercise}`` blocks, for the book's student edition.
    """
    nb = copy.deepcopy(nb)
    cells = []
    for cell in nb.cells:
        grading = cell.get("metadata", {}).get("grading", {})
        if grading.get("student") is False:
            continue
        if cell.cell_type == "code":
            cell.source = strip_solutions(cell.source)
            cell.outputs = []
            cell.execution_count = None
            tags = [t for t in cell.metadata.get("tags", []) if t != "hide-input"]
            if tags:
                cell.metadata["tags"] = tags
            else:
                cell.metadata.pop("tags", None)
            cell.metadata.pop("execution", None)
        elif cell.cell_type == "markdown" and plain_markdown:
            cell.source = _plain_markdown(cell.source)
        cells.append(cell)
    nb.cells = cells
    return nb


def write_student_versions(notebooks, out_dir) -> list[Path]:
    """Write the student version of each instructor notebook into ``out_dir``.

    Returns
    -------
    list of Path
        The files written, named like the sources.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for src in map(Path, notebooks):
        nb = nbformat.read(src, as_version=4)
        target = out_dir / src.name
        nbformat.write(student_notebook(nb), target)
        written.append(target)
    return written
