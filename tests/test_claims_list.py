"""The claims list, ``chapters/README.md``, quotes what the committed notebooks really print.

Every figure the fourth column ("Checked by") gives is a backquoted line that a notebook named in the
same row (``Ch. N`` or ``Ex. N``) prints: a ``check passed: ...`` message, quoted without the prefix, or
any other printed line. Figures outside backquotes are not allowed there, so the list cannot go stale
when a notebook's numbers change. The sixth column names the ``lib`` functions where the computation
lives; each must exist.
"""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import nbformat
import pytest

CHAPTERS = Path(__file__).resolve().parents[1] / "chapters"
ROW = re.compile(r"^\|\s*(\d+)\s*\|")


def notebook_name(path: Path) -> str:
    """``Ch. 5`` for ``chapters/05_policy_gradient.ipynb``, ``Ex. 2`` for ``exercises/02_...``."""
    number = int(path.name[:2])
    return f"Ex. {number}" if path.parent.name == "exercises" else f"Ch. {number}"


def printed_lines(path: Path) -> set[str]:
    """The lines the committed notebook prints.

    A ``check passed: ...`` message is given without its prefix, with its continuation lines (indented
    by four spaces) joined by one space; every other printed line is given without trailing spaces.
    """
    lines = set()
    for cell in nbformat.read(path, as_version=4).cells:
        for output in cell.get("outputs", []):
            if output.get("output_type") != "stream":
                continue
            text = output.get("text", "")
            for m in re.finditer(r"check passed: (.*(?:\n    .*)*)", text):
                lines.add(" ".join(part.strip() for part in m.group(1).split("\n")))
            lines.update(line.rstrip() for line in text.splitlines())
    return lines


def printed() -> dict[str, set[str]]:
    return {notebook_name(p): printed_lines(p) for p in sorted(CHAPTERS.rglob("[0-9][0-9]_*.ipynb"))}


def claim_rows() -> list[list[str]]:
    """The cells of every numbered row of the claims tables (``\\|`` inside a cell is kept)."""
    rows = []
    for line in (CHAPTERS / "README.md").read_text().splitlines():
        if ROW.match(line) and "In the book" not in line:
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
            if len(cells) >= 5:
                rows.append(cells)
    return rows


def quotes(cell: str) -> list[str]:
    """The backquoted quotes of a cell (labels and keys, one word, left out)."""
    return [q.replace("\\|", "|") for q in re.findall(r"`([^`]+)`", cell) if " " in q]


def matches(quote: str, line: str) -> bool:
    """``quote`` is ``line``, where ``...`` in the quote stands for any text."""
    return re.fullmatch(".*".join(map(re.escape, quote.split("..."))), line) is not None


def named_notebooks(row: list[str]) -> set[str]:
    return set(re.findall(r"\b(?:Ch|Ex)\. \d", " ".join(row[2:4])))


CLAIMS = claim_rows()
PRINTED = printed()


def test_the_claims_tables_are_found_with_their_quotes():
    assert len(CLAIMS) > 60
    assert sum(len(quotes(row[3])) for row in CLAIMS) > 100


@pytest.mark.parametrize("row", CLAIMS, ids=[row[0] for row in CLAIMS])
def test_every_quote_is_printed_by_a_notebook_the_row_names(row):
    notebooks = named_notebooks(row)
    for quote in quotes(row[3]):
        assert notebooks, f"row {row[0]} quotes {quote!r} but names no notebook (Ch. N or Ex. N)"
        assert any(matches(quote, line) for nb in notebooks for line in PRINTED.get(nb, ())), (
            f"row {row[0]}: no notebook of {sorted(notebooks)} prints {quote!r}"
        )


def figures_outside_quotes(cell: str) -> list[str]:
    """Numbers in a cell that are not inside a quote, a formula or a reference to a row or notebook."""
    text = re.sub(r"`[^`]*`", " ", cell)
    text = re.sub(r"\$[^$]*\$", " ", text)
    text = re.sub(r"\brows? \d+(?:[–-]\d+)?(?:(?:,| and) \d+)*", " ", text)
    text = re.sub(r"\b(?:Ch|Ex)\. \d\b", " ", text)
    text = re.sub(r"\bq\d+\b", " ", text)
    return re.findall(r"\d[\d.,%]*", text)


@pytest.mark.parametrize("row", CLAIMS, ids=[row[0] for row in CLAIMS])
def test_no_figure_is_quoted_outside_a_printed_line(row):
    assert not figures_outside_quotes(row[3]), (
        f"row {row[0]} gives figures {figures_outside_quotes(row[3])} that are not a printed line in backquotes"
    )


def resolve(name: str):
    """The object ``lib.a.b`` names, by importing ``lib.a`` and following attributes."""
    parts = name.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ModuleNotFoundError:
            continue
        for attr in parts[cut:]:
            obj = getattr(obj, attr)
        return obj
    raise ModuleNotFoundError(name)


@pytest.mark.parametrize("row", CLAIMS, ids=[row[0] for row in CLAIMS])
def test_the_lib_column_names_functions_that_exist(row):
    assert len(row) == 6, f"row {row[0]} has {len(row)} columns; the sixth names the lib functions (or —)"
    names = re.findall(r"`([^`]+)`", row[5])
    assert names or row[5] == "—", f"row {row[0]}: the lib column must name functions in backquotes or be —"
    for name in names:
        assert name.startswith("lib."), f"row {row[0]}: {name!r} is not a lib name"
        assert callable(resolve(name)), f"row {row[0]}: {name} is not a function or class"
