"""Shared fixtures: the book, built once per test session as strictly as CI builds it.

The build is the Makefile's (``jupyter-book build . $(JB_FLAGS)``, warnings as errors,
nitpicky references) into a private folder, so the tests never touch ``_build/html``.
A warning, a broken reference or a notebook that fails to execute fails every test that
uses the book, with the build's own words.

nbval runs first, and the notebooks it executed go into the book's execution cache
(:class:`NotebooksToCache`), so the build, started in the background once nbval is done,
renders this session's outputs instead of executing every notebook again; the cache is
emptied first if ``lib``, the configuration or the dependencies changed
(``tests/book_cache.py``). Every session ends with the seconds of each group of tests
(:class:`TimeReport`), kept in ``_build/test-times.txt``.

``make test`` spreads the tests over several pytest-xdist workers (``--dist loadgroup``).
Each test file is one group, so a file's module fixtures still run once and a notebook's cells
share one kernel (:class:`GroupMarks`). The notebooks are handed out first; the worker that
finishes the last starts the one build, and the workers that read the book wait for it
(:class:`SharedBuild`); what any worker adds to the ``book`` section reaches the session's report.
"""

from __future__ import annotations

import datetime as dt
import fcntl
import functools
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections import defaultdict
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

BOOK_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

import book_cache  # noqa: E402
from browser_utils import toc_docnames  # noqa: E402

_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_PROBLEM = re.compile(r"(^|: )(WARNING|ERROR|CRITICAL|SEVERE):")
_SUMMARY = pytest.StashKey[list]()
_BUILD = pytest.StashKey[dict]()
_WANTS_BUILD = pytest.StashKey[bool]()
_TO_CACHE = pytest.StashKey["NotebooksToCache"]()
_HAS_CELLS = pytest.StashKey[bool]()
#: How long a test of the book waits for the strict build, in seconds.
BUILD_TIMEOUT = 900.0

#: The groups of the time report, each test counted once, in the first group it belongs to
#: (a browser test also reads the book, a grader test may too).
GROUPS = ("browser", "grader", "notebooks", "lab", "bench", "book", "unit")
#: Where the time report of the last session is kept (the appendix quotes it).
TIMES_REPORT = BOOK_ROOT / "_build" / "test-times.txt"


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
    config.pluginmanager.register(TimeReport(config), "socrl-time-report")
    config.pluginmanager.register(GroupMarks(), "socrl-group-marks")
    config.pluginmanager.register(SharedBuild(config), "socrl-shared-build")


def group_of(keywords) -> str:
    """The group of a test in the time report: the first of :data:`GROUPS` among its markers."""
    return next((g for g in GROUPS[:-1] if g in keywords), "unit")


def time_report(times: dict[str, dict], wall: float, slowest: int = 25) -> list[str]:
    """The lines of the time report: seconds per group, then the slowest tests.

    Parameters
    ----------
    times
        ``{nodeid: {"seconds": setup + call + teardown, "group": name}}``.
    wall
        Seconds of the whole session, from configuration to the summary.
    slowest
        How many of the slowest tests to list.
    """
    by_group: dict[str, list[float]] = defaultdict(list)
    for entry in times.values():
        by_group[entry["group"]].append(entry["seconds"])
    total = sum(sum(v) for v in by_group.values())
    lines = [f"{'group':<10} {'tests':>6} {'seconds':>9} {'share':>6}"]
    for group in GROUPS:
        seconds = by_group.get(group, [])
        share = sum(seconds) / total if total else 0.0
        lines.append(f"{group:<10} {len(seconds):>6} {sum(seconds):>9.1f} {share:>6.0%}")
    lines.append(f"{'all':<10} {len(times):>6} {total:>9.1f}   (wall {wall:.1f} s)")
    lines += ["", f"slowest {slowest} tests (setup + call + teardown):"]
    ranked = sorted(times.items(), key=lambda kv: kv[1]["seconds"], reverse=True)[:slowest]
    lines += [f"{e['seconds']:8.2f} s  {e['group']:<9} {nodeid}" for nodeid, e in ranked]
    return lines


class TimeReport:
    """Where the session's time went: seconds per group and the slowest tests.

    Printed at the end of the session and written to :data:`TIMES_REPORT`. Each test's
    seconds are its setup, call and teardown (a test that waits for the book build first
    carries the wait); with ``pytest-xdist`` the reports of every worker count.
    """

    def __init__(self, config: pytest.Config) -> None:
        self.config = config
        self.started = time.perf_counter()
        self.times: dict[str, dict] = {}

    def pytest_runtest_logreport(self, report: pytest.TestReport) -> None:
        entry = self.times.setdefault(report.nodeid, {"seconds": 0.0, "group": group_of(report.keywords)})
        entry["seconds"] += report.duration

    def pytest_sessionfinish(self, session: pytest.Session) -> None:
        if hasattr(self.config, "workeroutput"):
            self.config.workeroutput["socrl_summary"] = list(self.config.stash.get(_SUMMARY, []))

    @pytest.hookimpl(optionalhook=True)
    def pytest_testnodedown(self, node, error) -> None:
        """Take the ``book`` lines of a pytest-xdist worker that has finished."""
        lines = self.config.stash[_SUMMARY]
        lines += [line for line in getattr(node, "workeroutput", {}).get("socrl_summary", []) if line not in lines]

    @pytest.hookimpl(trylast=True)
    def pytest_terminal_summary(self, terminalreporter, exitstatus: int) -> None:
        lines = self.config.stash.get(_SUMMARY, [])
        if lines:
            terminalreporter.section("book")
            for line in lines:
                terminalreporter.write_line(line)
        if not self.times or hasattr(self.config, "workerinput"):
            return
        report = time_report(self.times, time.perf_counter() - self.started)
        terminalreporter.section("time by group")
        for line in report[: len(GROUPS) + 2]:
            terminalreporter.write_line(line)
        load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
        header = [f"pytest {' '.join(self.config.invocation_params.args)}",
                  f"{dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M} UTC, {os.cpu_count()} cores, "
                  f"load average {load}, exit status {exitstatus}", ""]
        TIMES_REPORT.parent.mkdir(parents=True, exist_ok=True)
        TIMES_REPORT.write_text("\n".join(header + report + [""] + lines) + "\n", encoding="utf8")
        terminalreporter.write_line(f"time report: {TIMES_REPORT}")


@pytest.fixture(scope="session")
def summary(pytestconfig: pytest.Config) -> list[str]:
    """Lines printed in the ``book`` section at the end of the test session."""
    return pytestconfig.stash[_SUMMARY]


def _start_build(config: pytest.Config) -> dict:
    """Start the strict build in the background; the other tests run while it works."""
    shared = config.pluginmanager.get_plugin("socrl-shared-build")
    with shared.cache_turn():
        shared.prepare_cache()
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


class GroupMarks:
    """Mark each test with its slow group, so that ``-m`` can select or leave out a group.

    Registered as a plugin of the session, not left as this conftest's own hook, which would
    see only the items below ``tests/`` and miss nbval's items under ``chapters/``.

    Each test also gets its pytest-xdist group (``xdist_group``, used by ``--dist loadgroup``):
    its file, so that a notebook's cells share one kernel and a file's fixtures run once; the
    browser's files (``test_browser*.py``) are one group, as they judge the same page visits.
    """

    @staticmethod
    def pytest_itemcollected(item: pytest.Item) -> None:
        name = item.path.name
        if item.path.suffix == ".ipynb":
            item.add_marker("notebooks")
        elif name in _GROUP_OF_FILE:
            item.add_marker(_GROUP_OF_FILE[name])
        elif name.startswith("test_grading"):
            item.add_marker("grader")
        if "built_book" in getattr(item, "fixturenames", ()):
            item.add_marker("book")
        item.add_marker(pytest.mark.xdist_group("browser" if name.startswith("test_browser") else name))


def _is_notebook_cell(item: pytest.Item) -> bool:
    """An nbval item: one code cell of a notebook, run in the notebook's kernel."""
    return item.path.suffix == ".ipynb" and hasattr(item, "cell_num") and hasattr(item, "test_outputs")


class NotebooksToCache:
    """Give the book build the notebooks nbval executed, so it need not execute them again.

    nbval runs every code cell of a notebook in one kernel started in the notebook's folder,
    as the book's execution does. When the last cell of a notebook is done, the notebook with
    the outputs this session's kernel produced goes into the book's execution cache
    (:func:`book_cache.store`), unless a cell was skipped, raised (save a cell tagged
    ``raises-exception``) or took longer than the book's per-cell ``execute.timeout``: then
    that notebook's outputs from an earlier run are removed from the cache too
    (:func:`book_cache.forget`), and the build executes it itself and reports what the
    book's own execution finds.
    Once the last notebook is done the strict build starts, in the background. With
    pytest-xdist the notebooks are spread over the workers; they take turns at the cache,
    and the worker that finishes the session's last notebook starts the build
    (:class:`SharedBuild`).
    """

    def __init__(self, config: pytest.Config, notebooks: set[Path], timeout: float) -> None:
        self.config = config
        self.notebooks = {str(path) for path in notebooks}
        self.timeout = timeout
        self.outputs: dict[Path, dict[int, list]] = {}
        self.slow: set[str] = set()
        self.seconds: dict[str, float] = defaultdict(float)
        self.done: list[dict] = []

    def pytest_runtest_logreport(self, report: pytest.TestReport) -> None:
        notebook = report.nodeid.split("::")[0]
        if notebook.endswith(".ipynb"):
            self.seconds[notebook] += report.duration
            if report.when == "call" and report.duration > self.timeout:
                self.slow.add(notebook)

    def pytest_runtest_teardown(self, item: pytest.Item, nextitem: pytest.Item | None) -> None:
        if not _is_notebook_cell(item):
            return
        path = item.path.resolve()
        if item.test_outputs is not None and not getattr(item.parent, "timed_out", False):
            self.outputs.setdefault(path, {})[item.cell_num] = list(item.test_outputs)
        if nextitem is None or nextitem.parent is not item.parent:
            self._finish(path, item.nodeid.split("::")[0])

    def _finish(self, path: Path, notebook: str) -> None:
        outputs = self.outputs.pop(path, {})
        nb = None if notebook in self.slow else book_cache.executed_notebook(path, outputs)
        shared = self.config.pluginmanager.get_plugin("socrl-shared-build")
        with shared.cache_turn():
            try:
                shared.prepare_cache()
                if nb is None:
                    book_cache.forget(BOOK_ROOT, path)
                    record = {"notebook": notebook, "stored": False, "note": notebook}
                else:
                    book_cache.store(BOOK_ROOT, path, nb, self.seconds[notebook])
                    record = {"notebook": notebook, "stored": True, "note": notebook}
            except Exception as error:  # noqa: BLE001 - a cache that cannot be written costs time, not a result
                record = {"notebook": notebook, "stored": False, "note": f"{notebook} (cache not written: {error})"}
            self.done = shared.notebook_done({**record, "path": str(path)}, self.done)
        last = self.notebooks <= {r["path"] for r in self.done}
        if last and _BUILD not in self.config.stash and self.config.stash.get(_WANTS_BUILD, False):
            self.config.stash[_BUILD] = _start_build(self.config)
            shared.publish_when_done(self.summary())

    def summary(self) -> list[str]:
        stored = [r["note"] for r in self.done if r["stored"]]
        refused = [r["note"] for r in self.done if not r["stored"]]
        lines = [f"execution cache: {len(stored)} notebooks executed by nbval handed to the book build"]
        if refused:
            lines.append(f"execution cache: not handed over (the build executes them): {', '.join(refused)}")
        return lines


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(session: pytest.Session, config: pytest.Config, items: list) -> None:
    """Run nbval first, the tests of the built book last, and start the build in between.

    The strict build starts in the background as soon as nbval has executed the last notebook
    (at once in a session without nbval), so that it renders the outputs nbval produced and
    overlaps the unit and grader tests. It runs after ``-m`` and ``-k`` have deselected tests,
    so a session without book tests builds nothing.

    With pytest-xdist the order is that of the work handed out (``--no-loadscope-reorder``,
    :func:`_handed_out`). A worker starts the build only after the last nbval cell, or, in a
    session without nbval, with the first test of the built book (:class:`SharedBuild`).
    """
    uses_book = {id(item) for item in items if "built_book" in getattr(item, "fixturenames", ())}
    cells = [item for item in items if _is_notebook_cell(item)]
    config.stash[_HAS_CELLS] = bool(cells)
    if hasattr(config, "workerinput"):
        items.sort(key=functools.partial(_handed_out, reads={i.path for i in items if id(i) in uses_book}))
    if not uses_book and not cells:
        return
    if not hasattr(config, "workerinput"):
        first, last = {id(i) for i in cells}, uses_book
        items[:] = ([i for i in items if id(i) in first] + [i for i in items if id(i) not in first | last]
                    + [i for i in items if id(i) in last and id(i) not in first])
    config.stash[_WANTS_BUILD] = bool(uses_book)
    if cells:
        notebooks = {item.path.resolve() for item in cells}
        plugin = NotebooksToCache(config, notebooks, execution_timeout())
        config.pluginmanager.register(plugin, "socrl-notebooks-to-cache")
        config.stash[_TO_CACHE] = plugin
    elif uses_book and not hasattr(config, "workerinput"):
        config.stash[_BUILD] = _start_build(config)


def _handed_out(item: pytest.Item, reads: set[Path]) -> int:
    """Where the file of ``item`` comes in the work handed to pytest-xdist's workers.

    The notebooks first; then the browser's files, the longest work that needs the book (their
    worker waits for the build); then the grader's files, which keep the other workers busy
    meanwhile; then the other files that read the book, by then built; then the rest. ``reads``
    holds the files that read the book.
    """
    name = item.path.name
    if _is_notebook_cell(item):
        return 0
    if item.path in reads:
        return 1 if name.startswith("test_browser") else 3
    return 2 if name.startswith("test_grading") else 4


def execution_timeout() -> float:
    """The book's per-cell execution timeout in seconds (``execute.timeout`` of ``_config.yml``)."""
    config = yaml.safe_load((BOOK_ROOT / "_config.yml").read_text(encoding="utf8"))
    return float((config.get("execute") or {}).get("timeout", 30))


def pytest_unconfigure(config: pytest.Config) -> None:
    build = config.stash.get(_BUILD, None)
    if build is not None and build["proc"].poll() is None:
        build["proc"].kill()
        build["proc"].wait()


def _wait_for(build: dict) -> dict:
    """Wait for a started build; return what :func:`built_book` reports of it, as JSON data."""
    try:
        returncode = build["proc"].wait(timeout=BUILD_TIMEOUT)
    except subprocess.TimeoutExpired:
        build["proc"].kill()
        build["proc"].wait()
        returncode = f"killed after {BUILD_TIMEOUT:.0f} s"
    finally:
        build["log_file"].close()
    return {"out": str(build["out"]), "command": build["command"], "docnames": build["docnames"],
            "seconds": time.perf_counter() - build["started"], "returncode": returncode}


@contextmanager
def _locked(path: Path) -> Iterator[None]:
    with open(path, "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _write_json(path: Path, data: dict) -> None:
    part = path.with_suffix(".part")
    part.write_text(json.dumps(data), encoding="utf8")
    part.replace(path)


class SharedBuild:
    """One strict build for a whole session, whichever pytest-xdist worker needs it.

    The controller gives every worker one folder (``workerinput["socrl_shared"]``). There the
    workers that run notebooks take turns at the execution cache and record each notebook they
    finish; the one that finishes the last starts the build and writes ``book.json`` when it is done
    (:meth:`publish_when_done`); a worker's :func:`built_book` waits for that file. In a session
    without nbval, the first worker to need the book builds it, under a lock the others wait on.
    Outside pytest-xdist, :func:`built_book` waits for its own session's build.
    """

    def __init__(self, config: pytest.Config) -> None:
        self.config = config
        self.folder: Path | None = None
        shared = getattr(config, "workerinput", {}).get("socrl_shared")
        self.shared = Path(shared) if shared else None
        self.record = self.shared / "book.json" if self.shared else None
        self.prepared = False

    @contextmanager
    def cache_turn(self) -> Iterator[None]:
        """Hold the execution cache alone among the workers (outside pytest-xdist, at once)."""
        if self.shared is None:
            yield
        else:
            with _locked(self.shared / "cache.lock"):
                yield

    def prepare_cache(self) -> None:
        """Empty a stale execution cache (:func:`book_cache.prepare`) once in the session, first.

        Call it in :meth:`cache_turn`.
        """
        marker = self.shared / "cache-prepared" if self.shared else None
        if not self.prepared and not (marker and marker.exists()):
            book_cache.prepare(BOOK_ROOT)
            if marker:
                marker.touch()
        self.prepared = True

    def notebook_done(self, record: dict, done: list[dict]) -> list[dict]:
        """Add a notebook's record to those done; return every worker's records (in :meth:`cache_turn`)."""
        if self.shared is None:
            return [*done, record]
        folder = self.shared / "notebooks"
        folder.mkdir(exist_ok=True)
        name = hashlib.sha256(record["path"].encode()).hexdigest()[:16]
        _write_json(folder / f"{name}.json", record)
        return [json.loads(f.read_text(encoding="utf8")) for f in sorted(folder.glob("*.json"))]

    @pytest.hookimpl(optionalhook=True)
    def pytest_configure_node(self, node) -> None:
        if self.folder is None:
            self.folder = Path(tempfile.mkdtemp(prefix="socrl-tests-"))
        node.workerinput["socrl_shared"] = str(self.folder)

    def pytest_unconfigure(self, config: pytest.Config) -> None:
        if self.folder is not None:
            shutil.rmtree(self.folder, ignore_errors=True)

    def publish_when_done(self, cache_lines: list[str]) -> None:
        """Write ``book.json`` once the build started on this worker ends (in a thread)."""
        if self.record is None:
            return
        build = self.config.stash[_BUILD]
        thread = threading.Thread(target=lambda: _write_json(self.record, {**_wait_for(build), "cache": cache_lines}),
                                  daemon=True)
        build["waiter"] = thread
        thread.start()

    def finished(self) -> dict:
        """The finished build: wait for this session's, or for the one of the workers."""
        config = self.config
        if self.record is None:
            build = config.stash.get(_BUILD, None) or _start_build(config)
            config.stash[_BUILD] = build
            to_cache = config.stash.get(_TO_CACHE, None)
            return {**_wait_for(build), "cache": to_cache.summary() if to_cache else []}
        if config.stash.get(_HAS_CELLS, False):
            deadline = time.monotonic() + 2 * BUILD_TIMEOUT
            while not self.record.exists():
                if time.monotonic() > deadline:
                    pytest.fail(f"no strict build finished within {2 * BUILD_TIMEOUT:.0f} s "
                                "(it starts when the worker running the notebooks has run them all)",
                                pytrace=False)
                time.sleep(0.5)
        else:
            with _locked(self.record.with_suffix(".lock")):
                if not self.record.exists():
                    build = _start_build(config)
                    config.stash[_BUILD] = build
                    _write_json(self.record, {**_wait_for(build), "cache": []})
        return json.loads(self.record.read_text(encoding="utf8"))


@pytest.fixture(scope="session")
def built_book(pytestconfig: pytest.Config, summary: list[str]) -> BuiltBook:
    """The book, built once for the session, strictly; fail with the build log on any problem."""
    done = pytestconfig.pluginmanager.get_plugin("socrl-shared-build").finished()
    out, command, docnames = Path(done["out"]), done["command"], done["docnames"]
    returncode, seconds = done["returncode"], done["seconds"]
    log = _ANSI.sub("", (out / "build.log").read_text(encoding="utf8"))
    html = out / "_build" / "html"
    problems = [line for line in log.splitlines() if _PROBLEM.search(line)]
    reports = sorted((html / "reports").rglob("*.log")) if (html / "reports").exists() else []
    summary += done["cache"]
    executed, cached = log.count("Executing notebook using"), log.count("Using cached notebook")
    summary.append(f"strict book build: done {seconds:.1f} s after it started, in the background (exit {returncode}); "
                   f"{executed} notebooks executed, {cached} from the execution cache")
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
