"""Shared fixtures: the book, built once per test session as strictly as CI builds it.

The build is the Makefile's (``jupyter-book build . $(JB_FLAGS)``, warnings as errors,
nitpicky references) into a private folder, so the tests never touch ``_build/html``.
A warning, a broken reference or a notebook that fails to execute fails every test that
uses the book, with the build's own words.
"""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

BOOK_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from browser_utils import toc_docnames  # noqa: E402

_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_PROBLEM = re.compile(r"(^|: )(WARNING|ERROR|CRITICAL|SEVERE):")
_SUMMARY = pytest.StashKey[list]()
_BUILD = pytest.StashKey[dict]()


def jupyter_book_flags() -> list[str]:
    """Return the ``JB_FLAGS`` of the Makefile: the one place the build's strictness is set."""
    match = re.search(r"^JB_FLAGS\s*:?=\s*(.+)$", (BOOK_ROOT / "Makefile").read_text(), re.M)
    if match is None:
        raise RuntimeError("Makefile: no JB_FLAGS line; the tests build with the same flags")
    flags = match.group(1).split()
    missing = {"-W", "-n", "--keep-going"} - set(flags)
    if missing:
        raise RuntimeError(f"Makefile JB_FLAGS lacks {sorted(missing)}: the build must be strict")
    return flags


@dataclass(frozen=True)
class BuiltBook:
    """A finished strict build.

    ``html`` is its ``_build/html``, ``log`` its full output, ``docnames`` the documents of
    ``_toc.yml`` as it was when the build started, in reading order.
    """

    html: Path
    log: str
    seconds: float
    docnames: list[str]


def pytest_configure(config: pytest.Config) -> None:
    config.stash[_SUMMARY] = []


def pytest_terminal_summary(terminalreporter, exitstatus: int, config: pytest.Config) -> None:
    lines = config.stash.get(_SUMMARY, [])
    if lines:
        terminalreporter.section("book")
        for line in lines:
            terminalreporter.write_line(line)


@pytest.fixture(scope="session")
def summary(pytestconfig: pytest.Config) -> list[str]:
    """Lines printed in the ``book`` section at the end of the test session."""
    return pytestconfig.stash[_SUMMARY]


def _start_build() -> dict:
    """Start the strict build in the background; the other tests run while it works."""
    out = Path(tempfile.mkdtemp(prefix="socrl-book-"))
    command = [str(Path(sys.executable).with_name("jupyter-book")), "build", ".", "--path-output", str(out)]
    command += jupyter_book_flags()
    log_file = open(out / "build.log", "w", encoding="utf8")
    proc = subprocess.Popen(command, cwd=BOOK_ROOT, stdout=log_file, stderr=subprocess.STDOUT)
    return {"out": out, "command": command, "proc": proc, "log_file": log_file,
            "docnames": toc_docnames(BOOK_ROOT), "started": time.perf_counter()}


# The slow groups, by where a test lives or what it uses; `make unit` leaves them all out
# (`pytest -m "not (book or browser or grader or notebooks or lab or bench)"`).
_GROUP_OF_FILE = {"test_browser.py": "browser", "test_lab.py": "lab", "test_benchmarks.py": "bench"}


def pytest_itemcollected(item: pytest.Item) -> None:
    """Mark each test with its slow group, so that ``-m`` can select or leave out a group."""
    name = item.path.name
    if item.path.suffix == ".ipynb":
        item.add_marker("notebooks")
    elif name in _GROUP_OF_FILE:
        item.add_marker(_GROUP_OF_FILE[name])
    elif name.startswith("test_grading"):
        item.add_marker("grader")
    if "built_book" in getattr(item, "fixturenames", ()):
        item.add_marker("book")


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(session: pytest.Session, config: pytest.Config, items: list) -> None:
    """Run the tests of the built book last and start the build now, so it overlaps the rest.

    It runs after ``-m`` and ``-k`` have deselected tests, so a session without book tests
    builds nothing.
    """
    uses_book = {id(item) for item in items if "built_book" in getattr(item, "fixturenames", ())}
    if not uses_book:
        return
    items[:] = [i for i in items if id(i) not in uses_book] + [i for i in items if id(i) in uses_book]
    config.stash[_BUILD] = _start_build()


def pytest_unconfigure(config: pytest.Config) -> None:
    build = config.stash.get(_BUILD, None)
    if build is not None and build["proc"].poll() is None:
        build["proc"].kill()
        build["proc"].wait()


@pytest.fixture(scope="session")
def built_book(pytestconfig: pytest.Config, summary: list[str]) -> BuiltBook:
    """The book, built once for the session, strictly; fail with the build log on any problem."""
    build = pytestconfig.stash.get(_BUILD, None) or _start_build()
    pytestconfig.stash[_BUILD] = build
    out, command, docnames, started = build["out"], build["command"], build["docnames"], build["started"]
    try:
        returncode = build["proc"].wait(timeout=900)
    finally:
        build["log_file"].close()
    seconds = time.perf_counter() - started
    log = _ANSI.sub("", (out / "build.log").read_text(encoding="utf8"))
    html = out / "_build" / "html"
    problems = [line for line in log.splitlines() if _PROBLEM.search(line)]
    reports = sorted((html / "reports").rglob("*.log")) if (html / "reports").exists() else []
    summary.append(f"strict book build: done {seconds:.1f} s after it started, in the background (exit {returncode})")
    if returncode != 0 or problems or reports:
        report_text = "".join(
            f"\n--- execution report {r.relative_to(html)} ---\n{r.read_text()[-3000:]}"
            for r in reports
        )
        tail = "\n".join(log.splitlines()[-40:])
        pytest.fail(
            f"strict book build `{' '.join(command)}` failed (exit {returncode}) "
            f"with {len(problems)} warning(s)/error(s):\n"
            + "\n".join(problems)
            + report_text
            + f"\n--- last lines of the build log ({out / 'build.log'}) ---\n{tail}",
            pytrace=False,
        )
    return BuiltBook(html=html, log=log, seconds=seconds, docnames=docnames)
