"""The claims list, ``chapters/README.md``, quotes checks that the committed notebooks really print."""

from __future__ import annotations

import re
from pathlib import Path

import nbformat

CHAPTERS = Path(__file__).resolve().parents[1] / "chapters"


def printed_checks() -> set[str]:
    """Every ``check passed: ...`` message in the outputs of the committed notebooks, without the prefix.

    A long message continues on lines indented by four spaces; they are joined with one space.
    """
    lines = set()
    for path in CHAPTERS.rglob("*.ipynb"):
        for cell in nbformat.read(path, as_version=4).cells:
            for output in cell.get("outputs", []):
                text = output.get("text", "") if output.get("output_type") == "stream" else ""
                for m in re.finditer(r"check passed: (.*(?:\n    .*)*)", text):
                    lines.add(" ".join(part.strip() for part in m.group(1).split("\n")))
    return lines


def quoted_checks() -> list[str]:
    """The backquoted checks of the fourth column of the claims table (labels and keys, one word, left out)."""
    quotes = []
    for line in (CHAPTERS / "README.md").read_text().splitlines():
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
        if len(cells) >= 5 and cells[0].isdigit():
            quotes += [q.replace("\\|", "|") for q in re.findall(r"`([^`]+)`", cells[3]) if " " in q]
    return quotes


def matches(quote: str, line: str) -> bool:
    """``quote`` is ``line``, where ``...`` in the quote stands for any text."""
    return re.fullmatch(".*".join(map(re.escape, quote.split("..."))), line) is not None


def test_every_quoted_check_is_printed_by_a_committed_notebook():
    quotes = quoted_checks()
    assert len(quotes) > 50
    printed = printed_checks()
    missing = [q for q in quotes if not any(matches(q, line) for line in printed)]
    assert not missing, "chapters/README.md quotes checks that no notebook prints:\n" + "\n".join(missing)
