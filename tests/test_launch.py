"""Launching a notebook elsewhere: the configured repository, and the first cell that serves Colab.

The repository is set once, under ``repository`` in ``_config.yml``. The launch links of the
built pages are checked against it in ``test_book.py``; here, that the Makefile reads the same
address, that every notebook of the book starts with the Colab cell installing the package from
it, and that the cell does nothing outside Colab and installs the package on Colab.
"""

from __future__ import annotations

import io
import subprocess
import sys
import types
from contextlib import redirect_stderr, redirect_stdout

import nbformat
import pytest
import yaml
from browser_utils import BOOK_ROOT, toc_docnames, toc_source

sys.path.insert(0, str(BOOK_ROOT / "tools"))
import colab  # noqa: E402


def _repository() -> tuple[str, str]:
    config = yaml.safe_load((BOOK_ROOT / "_config.yml").read_text(encoding="utf8"))["repository"]
    return config["url"], config.get("branch", "main")


def _notebooks() -> list:
    return [p for p in map(toc_source, toc_docnames(BOOK_ROOT)) if p.suffix == ".ipynb"]


def test_the_makefile_reads_the_repository_from_the_config():
    url, branch = _repository()
    out = subprocess.run(["make", "-n", "--no-print-directory", "colab"], cwd=BOOK_ROOT, capture_output=True,
                         text=True, check=True).stdout
    assert f'tools/colab.py "{url}" "{branch}"' in out, out


@pytest.mark.parametrize("path", _notebooks(), ids=lambda p: p.stem)
def test_every_notebook_starts_with_the_colab_cell_of_the_configured_repository(path):
    url, branch = _repository()
    first = nbformat.read(path, as_version=4).cells[0]
    assert first.cell_type == "code" and first.get("id") == colab.CELL_ID, f"{path.name}: run make colab"
    assert first.source == colab.cell_source(url, branch), f"{path.name}: the Colab cell is stale; run make colab"
    assert first.metadata.get("tags") == colab.TAGS and first.outputs == []


def _run_cell(source: str, modules: dict) -> tuple[list, str]:
    """Execute the cell with ``subprocess.run`` recorded and ``modules`` loaded; the calls and the output."""
    calls = []
    fake_subprocess = types.ModuleType("subprocess")
    fake_subprocess.run = lambda *args, **kwargs: calls.append((args, kwargs))
    saved = {name: sys.modules.get(name) for name in [*modules, "subprocess"]}
    sys.modules.update(modules, subprocess=fake_subprocess)
    out = io.StringIO()
    try:
        with redirect_stdout(out), redirect_stderr(out):
            exec(compile(source, "<colab cell>", "exec"), {})
    finally:
        for name, module in saved.items():
            if module is None:
                sys.modules.pop(name, None)
            else:
                sys.modules[name] = module
    return calls, out.getvalue()


def test_the_colab_cell_does_nothing_outside_colab():
    assert "google.colab" not in sys.modules
    calls, printed = _run_cell(colab.cell_source(*_repository()), {})
    assert calls == [] and printed == ""


def test_on_colab_the_cell_installs_the_package_from_the_repository():
    url, branch = _repository()
    calls, _ = _run_cell(colab.cell_source(url, branch), {"google.colab": types.ModuleType("google.colab")})
    assert len(calls) == 1
    (command,), kwargs = calls[0]
    assert command[:4] == [sys.executable, "-m", "pip", "install"] and kwargs == {"check": True}
    assert command[-1] == f"socrl-book @ git+{url}@{branch}"


def test_writing_the_cell_again_changes_nothing_and_replaces_a_stale_one(tmp_path):
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_markdown_cell("# Title")])
    path = tmp_path / "n.ipynb"
    nbformat.write(nb, path)
    assert colab.write_cell(path, "https://github.com/a/b", "main")
    assert not colab.write_cell(path, "https://github.com/a/b", "main")
    assert colab.write_cell(path, "https://github.com/c/d", "dev")
    cells = nbformat.read(path, as_version=4).cells
    assert [c.cell_type for c in cells] == ["code", "markdown"]
    assert "git+https://github.com/c/d@dev" in cells[0].source
