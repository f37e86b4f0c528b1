"""The first cell of every notebook: on Google Colab it installs the book's package; elsewhere nothing.

Colab opens a notebook from the repository with a bare Python, where ``import lib`` fails;
this cell installs the package from the repository the launch buttons point at (``repository``
in ``_config.yml``, the one place the book's address is set). Locally, on Binder and on a
JupyterHub the package is installed already, and the cell does nothing: it acts only when the
module ``google.colab``, which Colab's kernel imports at start, is loaded. The book hides the cell
(tag ``remove-cell``).

``python tools/colab.py URL BRANCH NOTEBOOK...`` writes the cell into each notebook, replacing an
earlier version of it (``make colab`` does this with the configured repository); it changes no
other cell.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import nbformat

CELL_ID = "colab-install"
TAGS = ["remove-cell"]
# As `ruff format` writes it within the notebooks' line length (chapters/ruff.toml), which `make lint` checks.
TEMPLATE = '''# On Google Colab only: install the book's package, so that `import lib`
# works; elsewhere, nothing.
import sys

if "google.colab" in sys.modules:
    import subprocess

    package = (
        "{requirement}"
    )
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", package],
        check=True,
    )'''


def requirement(url: str, branch: str) -> str:
    """The pip requirement of the book's package in the repository ``url`` at ``branch``."""
    return f"socrl-book @ git+{url.rstrip('/')}@{branch}"


def cell_source(url: str, branch: str) -> str:
    """The source of the Colab cell for the repository ``url`` and ``branch``."""
    return TEMPLATE.format(requirement=requirement(url, branch))


def write_cell(path: Path, url: str, branch: str) -> bool:
    """Put the Colab cell first in the notebook ``path``; return whether the file changed."""
    nb = nbformat.read(path, as_version=4)
    cell = nbformat.v4.new_code_cell(cell_source(url, branch), id=CELL_ID, metadata={"tags": list(TAGS)})
    cell.execution_count = None
    cells = [c for c in nb.cells if c.get("id") != CELL_ID]
    old = next((c for c in nb.cells if c.get("id") == CELL_ID), None)
    if old is not None and old.source == cell.source and nb.cells[0] is old:
        return False
    nb.cells = [cell, *cells]
    nbformat.write(nb, path)
    return True


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("url", help="the repository, e.g. https://github.com/owner/name")
    parser.add_argument("branch")
    parser.add_argument("notebooks", nargs="+", type=Path)
    args = parser.parse_args(argv)
    changed = [str(p) for p in args.notebooks if write_cell(p, args.url, args.branch)]
    print(f"Colab cell for {requirement(args.url, args.branch)}: {len(changed)} notebook(s) changed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
