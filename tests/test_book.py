"""The strict book build: every page of the table of contents is built, nothing failed.

The build itself (warnings as errors, nitpicky references, every notebook executed) is the
``built_book`` fixture of ``conftest.py``; these tests read what it produced.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest
import yaml
from browser_utils import BOOK_ROOT, MATHJAX_VERSION, built_pages, toc_docnames, toc_source

# What a failed cell leaves in myst-nb's HTML: the traceback block and its lexer.
_TRACEBACK = re.compile(r'class="output traceback|highlight-ipythontb|Traceback \(most recent')
_EXTERNAL_ASSET = re.compile(
    r"""<(?:script|img|iframe|source|audio|video)\b[^>]*\bsrc=["'](?:https?:)?//"""
    r"""|<link\b[^>]*\brel=["'](?:stylesheet|preload|icon)["'][^>]*\bhref=["'](?:https?:)?//"""
    r"""|<link\b[^>]*\bhref=["'](?:https?:)?//[^>]*\brel=["'](?:stylesheet|preload|icon)""",
    re.IGNORECASE,
)
_CSS_EXTERNAL = re.compile(r"""(?:@import\s+|url\(\s*)["']?(?:https?:)?//""", re.IGNORECASE)


def _config() -> dict:
    return yaml.safe_load((BOOK_ROOT / "_config.yml").read_text(encoding="utf8"))


def _notebook_docnames(built_book) -> list[str]:
    return [d for d in built_book.docnames if toc_source(d).suffix == ".ipynb"]


def test_build_succeeded(built_book, summary):
    assert re.search(r"build succeeded", built_book.log), built_book.log[-3000:]
    pages = built_pages(built_book.html)
    summary.append(f"built pages: {len(pages)}")


def test_every_toc_page_became_an_html_page(built_book):
    docnames = built_book.docnames
    assert len(docnames) >= 2, "the table of contents should hold the intro and the chapters"
    missing = [d for d in docnames if not (built_book.html / f"{d}.html").is_file()]
    assert not missing, f"listed in _toc.yml but not built: {missing}"
    # Besides the TOC's pages, only indices that extensions generate (no source of their own).
    extra = set(built_pages(built_book.html)) - {f"{d}.html" for d in docnames}
    sourced = [p for p in extra if list((built_book.html / "_sources").glob(f"{p[:-5]}.*"))]
    assert not sourced, f"built from a source but not in _toc.yml: {sorted(sourced)}"


def test_every_toc_entry_has_a_source(built_book):
    for docname in built_book.docnames:
        assert toc_source(docname).is_file()


def test_no_notebook_failed_to_execute(built_book):
    assert not re.search(r"Executing notebook failed|CellExecutionError", built_book.log)
    failed = [
        page
        for page in built_pages(built_book.html)
        if _TRACEBACK.search((built_book.html / page).read_text(encoding="utf8"))
    ]
    assert not failed, f"pages showing a traceback in a cell output: {failed}"


def test_assets_are_served_from_the_book(built_book):
    """Nothing a page loads comes from the network: MathJax and every script are local."""
    offenders = []
    for page in built_pages(built_book.html) + ["search.html"]:
        text = (built_book.html / page).read_text(encoding="utf8")
        offenders += [f"{page}: {m.group(0)[:120]}" for m in _EXTERNAL_ASSET.finditer(text)]
    for css in (built_book.html / "_static").rglob("*.css"):
        text = css.read_text(encoding="utf8", errors="replace")
        offenders += [f"{css.name}: {m.group(0)}" for m in _CSS_EXTERNAL.finditer(text)]
    assert not offenders, "assets loaded from the network:\n" + "\n".join(offenders)


def test_mathjax_is_the_local_copy(built_book):
    mathjax_path = _config()["sphinx"]["config"]["mathjax_path"]
    assert not re.match(r"(https?:)?//", mathjax_path), mathjax_path
    local = built_book.html / "_static" / mathjax_path
    assert local.is_file(), f"{local} missing: MathJax was not copied into the book"
    version = MATHJAX_VERSION.encode()
    assert b'"' + version + b'"' in local.read_bytes(), f"expected MathJax {MATHJAX_VERSION} (the Makefile's)"
    math_pages = [
        page
        for page in built_pages(built_book.html)
        if 'class="math' in (built_book.html / page).read_text(encoding="utf8")
    ]
    for page in math_pages:
        text = (built_book.html / page).read_text(encoding="utf8")
        assert re.search(rf'<script[^>]*src="[./]*_static/{re.escape(mathjax_path)}', text), page


def test_notebook_pages_have_launch_and_download_buttons(built_book):
    """Binder and Colab open the notebook from the configured repository; .ipynb downloads."""
    config = _config()
    repo_url = config["repository"]["url"].rstrip("/")
    owner_repo = re.sub(r"^https://github\.com/", "", repo_url)
    branch = config["repository"].get("branch", "main")
    binder = config["launch_buttons"]["binderhub_url"].rstrip("/")
    colab = config["launch_buttons"]["colab_url"].rstrip("/")
    notebooks = _notebook_docnames(built_book)
    assert notebooks, "the book has no notebook pages"
    for docname in notebooks:
        text = (built_book.html / f"{docname}.html").read_text(encoding="utf8")
        expected = [
            f"{binder}/v2/gh/{owner_repo}/{branch}?urlpath=lab/tree/{docname}.ipynb",
            f"{colab}/github/{owner_repo}/blob/{branch}/{docname}.ipynb",
        ]
        for url in expected:
            assert f'href="{url}"' in text, f"{docname}: no launch link {url}"
        download = re.search(rf'href="([./]*_sources/{re.escape(docname)}\.ipynb)"', text)
        assert download, f"{docname}: no download-as-.ipynb button"
        assert (built_book.html / "_sources" / f"{docname}.ipynb").is_file()


def _make_install_command() -> list[str]:
    """The ``pip install`` of the Makefile's install step (what ``make book`` installs)."""
    makefile = (BOOK_ROOT / "Makefile").read_text()
    commands = [
        shlex.split(line.strip())
        for line in makefile.splitlines()
        if "pip install" in line and "-c constraints.txt" in line and "[" in line
    ]
    assert commands, "Makefile: no `pip install -c constraints.txt -e '.[...]'` step"
    return commands[0]


def test_binder_installs_what_make_book_installs():
    words = _make_install_command()
    extras = next(w for w in words if w.startswith(".["))
    lines = [
        line.split("#")[0].strip()
        for line in (BOOK_ROOT / "binder" / "requirements.txt").read_text().splitlines()
    ]
    lines = [line for line in lines if line]
    assert lines == ["-c ../constraints.txt", f"-e {extras}"], lines


@pytest.mark.parametrize(
    ("workflow", "command"), [("book.yml", "make book"), ("test.yml", "bash .ci/run")]
)
def test_workflows_run_the_make_targets(workflow, command):
    spec = yaml.safe_load((BOOK_ROOT / ".github" / "workflows" / workflow).read_text())
    runs = [
        step.get("run", "")
        for job in spec["jobs"].values()
        for step in job.get("steps", [])
    ]
    assert any(command in run for run in runs), f"{workflow} should run `{command}`: {runs}"
    if workflow == "test.yml":
        ci = (BOOK_ROOT / ".ci" / "run").read_text()
        assert re.search(r"^\s*make test\b", ci, re.M), ".ci/run should call make test"


def test_pages_workflow_publishes_the_built_book():
    spec = yaml.safe_load((BOOK_ROOT / ".github" / "workflows" / "book.yml").read_text())
    steps = [step for job in spec["jobs"].values() for step in job.get("steps", [])]
    uploads = [s for s in steps if str(s.get("uses", "")).startswith("actions/upload-pages")]
    assert uploads and uploads[0]["with"]["path"] == "_build/html"
    assert any(str(s.get("uses", "")).startswith("actions/deploy-pages") for s in steps)


def test_toc_docnames_reads_parts_chapters_and_sections(tmp_path: Path):
    (tmp_path / "_toc.yml").write_text(
        "format: jb-book\nroot: intro\nparts:\n"
        "  - caption: A\n    chapters:\n      - file: c/one.ipynb\n"
        "        sections:\n          - file: c/one_a\n      - file: c/two\n"
        "  - caption: B\n    chapters:\n      - file: x/ex1\n"
    )
    assert toc_docnames(tmp_path) == ["intro", "c/one", "c/one_a", "c/two", "x/ex1"]
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "two.md").write_text("# Two\n")
    assert toc_source("c/two", tmp_path) == tmp_path / "c" / "two.md"
    with pytest.raises(FileNotFoundError, match="no source for 'c/one'"):
        toc_source("c/one", tmp_path)


_RAW_ROLE = re.compile(r"\{(?:py:[a-z]+|doc|ref|numref|eq|cite(?::[a-z]+)?|prf:ref|math)\}")


def test_no_page_shows_an_unprocessed_role(built_book):
    """A mistyped role (``{py:func}{py:func}`x```) renders as its literal text: none may."""
    offenders = {}
    for page in built_pages(built_book.html):
        html = (built_book.html / page).read_text(encoding="utf8")
        text = re.sub(r"<pre\b.*?</pre>|<script\b.*?</script>|<[^>]+>", " ", html, flags=re.DOTALL)
        found = sorted(set(_RAW_ROLE.findall(text)))
        if found:
            offenders[page] = found
    assert not offenders, f"literal role markup in the rendered text: {offenders}"


def test_no_page_shows_an_empty_output_block(built_book):
    """A print split across two stream messages must not leave an empty box (``nb_merge_streams``)."""
    empty = re.compile(r'<div class="output stream[^"]*"><div class="highlight"><pre><span></span>\s*</pre>')
    pages = built_pages(built_book.html)
    offenders = [p for p in pages if empty.search((built_book.html / p).read_text(encoding="utf8"))]
    assert not offenders, f"pages with an empty output block: {offenders}"
