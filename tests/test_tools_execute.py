"""tools/execute.py: notebooks re-executed the way the book commits them."""

from __future__ import annotations

import sys

import nbformat
import pytest
from browser_utils import BOOK_ROOT

sys.path.insert(0, str(BOOK_ROOT / "tools"))
import colab  # noqa: E402
import execute  # noqa: E402

pytestmark = pytest.mark.notebooks


def _notebook(path, *sources, colab_first=True):
    cells = [nbformat.v4.new_code_cell(s) for s in sources]
    if colab_first:
        stale = nbformat.v4.new_code_cell(colab.cell_source("https://example.org/x", "main"), id=colab.CELL_ID)
        stale.execution_count = 7
        cells.insert(0, stale)
    nb = nbformat.v4.new_notebook(cells=cells)
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbformat.write(nb, path)


def test_runs_in_the_notebooks_folder_skips_the_colab_cell_and_merges_streams(tmp_path):
    (tmp_path / "data.txt").write_text("here\n")
    split_print = (
        "import sys, time\n"
        "sys.stdout.write('one'); sys.stdout.flush(); time.sleep(0.3)\n"
        "n = sys.stdout.write(' line\\n')"
    )
    path = tmp_path / "nb.ipynb"
    _notebook(path, "print(open('data.txt').read().strip())", split_print)
    execute.execute(path)
    nb = nbformat.read(path, as_version=4)
    first, reads, prints = nb.cells
    assert first.id == colab.CELL_ID and first.execution_count is None and not first.outputs
    assert [reads.execution_count, prints.execution_count] == [1, 2]
    assert reads.outputs[0].text == "here\n"
    assert [o.text for o in prints.outputs] == ["one line\n"]
    assert all("execution" not in c.metadata for c in nb.cells)


def test_a_failing_cell_leaves_the_notebook_unchanged(tmp_path):
    path = tmp_path / "nb.ipynb"
    _notebook(path, "x = 1", "raise ValueError('no')")
    before = path.read_bytes()
    with pytest.raises(Exception, match="no"):
        execute.execute(path)
    assert path.read_bytes() == before


def test_a_missing_notebook_is_named(tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        execute.main([str(tmp_path / "absent.ipynb")])
    assert stop.value.code == 2
    assert "no such notebook" in capsys.readouterr().err
