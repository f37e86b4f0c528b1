"""Smoke test of ``benchmarks/run.py``: the quick mode of two rows writes the table and plots.

No timing is asserted; the test checks that the script runs, that the table has the
machine line and one line per measurement, that the figures are redrawn from ``results.json``
alone, that the benchmarks hold no assertions (the unit tests assert), and that bad arguments
are refused.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RUN = ROOT / "benchmarks" / "run.py"


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(RUN), *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=120, check=False)


def test_quick_rows_write_table_and_plots(tmp_path):
    proc = _run("--quick", "--rows", "1,2", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    table = (tmp_path / "table.md").read_text(encoding="utf-8")
    first = table.splitlines()[0]
    for word in ("cores", "Python", "numpy", "UTC", "reference loop"):
        assert word in first
    lines = [ln for ln in table.splitlines() if ln.startswith("| ")]
    assert lines[0].startswith("| Row | Measurement")
    assert [ln.split("|")[1].strip() for ln in lines[1:]] == ["1", "1", "2", "2"]
    assert (tmp_path / "sampling.png").stat().st_size > 0
    assert (tmp_path / "accuracy.png").stat().st_size > 0
    payload = json.loads((tmp_path / "results.json").read_text(encoding="utf-8"))
    assert payload["quick"] is True
    start, end = payload["machine"]["reference_loop"]
    assert 0 < start < 60 and 0 < end < 60
    assert payload["details"]["1"]["ratio_100"] > 0
    slope = payload["details"]["2"]["slopes"]["total return (lecture)"]
    assert -1.5 < slope < 0


@pytest.mark.parametrize("rows", ["0", "9", "1,x", ""])
def test_bad_rows_are_refused(tmp_path, rows):
    proc = _run("--quick", "--rows", rows, "--out", str(tmp_path))
    assert proc.returncode != 0
    assert "--rows" in proc.stderr


def test_the_figures_are_drawn_from_the_recorded_numbers_alone(tmp_path):
    proc = _run("--quick", "--rows", "1,2", "--out", str(tmp_path / "run"))
    assert proc.returncode == 0, proc.stderr
    command = [sys.executable, str(ROOT / "benchmarks" / "plots.py"), str(tmp_path / "run" / "results.json"),
               str(tmp_path / "again")]
    redraw = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=120, check=False)
    assert redraw.returncode == 0, redraw.stderr
    assert sorted(p.name for p in (tmp_path / "again").iterdir()) == ["accuracy.png", "sampling.png"]


def test_the_benchmarks_measure_and_assert_nothing():
    for path in sorted((ROOT / "benchmarks").glob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        asserts = [node.lineno for node in ast.walk(tree) if isinstance(node, ast.Assert)]
        assert not asserts, f"{path.name}: assert on lines {asserts}; checks belong in the unit tests"
