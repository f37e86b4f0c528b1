"""The committed notebooks read without sideways scrolling: every printed line fits the output column.

At 1280 px the book's output column holds 76 monospace characters (``lib.evidence.WIDTH``); the
code column is narrower, and ``chapters/ruff.toml`` holds code lines to it (``make lint``).
"""

from __future__ import annotations

import nbformat
import pytest
from browser_utils import BOOK_ROOT

from lib.evidence import WIDTH

NOTEBOOKS = sorted((BOOK_ROOT / "chapters").glob("**/*.ipynb"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_every_printed_line_fits_the_output_column(path):
    nb = nbformat.read(path, as_version=4)
    wide = [
        (index, line)
        for index, cell in enumerate(nb.cells)
        for output in cell.get("outputs", [])
        if output.get("output_type") == "stream"
        for line in output.get("text", "").splitlines()
        if len(line) > WIDTH
    ]
    assert not wide, f"{path.name}: printed lines wider than {WIDTH} characters (cell, line): {wide}"
