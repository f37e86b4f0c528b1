"""Re-execute notebooks in place, the way the book commits them.

Each notebook runs from top to bottom in a fresh kernel started in the notebook's own folder, as
the book's build and nbval run it, with nbclient. Consecutive outputs of one stream are merged into
one (a print can otherwise reach the notebook in two pieces). The Colab cell (``tools/colab.py``),
which does nothing outside Colab, is not run, so its execution count stays empty and the other
cells count from 1. Outputs and counts are written back; sources and metadata are left as they
are, and no execution timestamps are recorded, so ``make strip --verify`` passes afterwards.

``python tools/execute.py NOTEBOOK...`` (``make execute`` runs it on every notebook) stops at the
first cell that raises and leaves that notebook unchanged.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import nbformat
from colab import CELL_ID
from nbclient import NotebookClient


def execute(path: Path, timeout: int = 600) -> float:
    """Execute the notebook ``path`` in place; return the seconds it took.

    Raises ``nbclient.exceptions.CellExecutionError`` if a cell fails; the file is then not
    written.
    """
    nb = nbformat.read(path, as_version=4)
    colab = [c for c in nb.cells if c.get("id") == CELL_ID]
    nb.cells = [c for c in nb.cells if c.get("id") != CELL_ID]
    client = NotebookClient(
        nb,
        timeout=timeout,
        kernel_name=nb.metadata.get("kernelspec", {}).get("name", "python3"),
        resources={"metadata": {"path": str(path.parent.resolve())}},
        coalesce_streams=True,
        record_timing=False,
    )
    started = time.perf_counter()
    client.execute()
    for cell in colab:
        cell.execution_count, cell.outputs = None, []
    nb.cells = colab + nb.cells
    nbformat.write(nb, path)
    return time.perf_counter() - started


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("notebooks", nargs="+", type=Path)
    parser.add_argument("--timeout", type=int, default=600, help="seconds a cell may take (default 600)")
    args = parser.parse_args(argv)
    missing = [str(p) for p in args.notebooks if not p.is_file()]
    if missing:
        parser.error(f"no such notebook: {', '.join(missing)}")
    for path in args.notebooks:
        print(f"{path}: executed in {execute(path, args.timeout):.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
