"""The student edition of the book holds no solution; the instructor edition holds them all.

Both editions are built strictly (the student one from the staging tree of
``python -m lib.grading edition``, after the session's instructor build, so that it
reuses the execution cache). Every line of every solution is looked for in the
student edition's exercise pages, their downloadable notebooks and the search index;
the same search in the instructor edition must find them, so the test can fail.
"""

from __future__ import annotations

import html as html_lib
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest
from conftest import jupyter_book_flags
from grading_support import EXERCISES, ROOT

from lib.grading.edition import STUDENT_COPIES, stage_student_edition
from lib.grading.student import BEGIN, END, student_notebook

NOTEBOOKS = sorted(EXERCISES.glob("*.ipynb"))


def _solution_lines() -> set[str]:
    lines = set()
    for path in NOTEBOOKS:
        for cell in nbformat.read(path, as_version=4).cells:
            inside = False
            for line in cell.source.splitlines():
                if line.strip() == BEGIN:
                    inside = True
                elif line.strip() == END:
                    inside = False
                elif inside and len(line.strip()) >= 16:
                    lines.add(" ".join(line.split()))
    return lines


def _text(path: Path) -> str:
    raw = path.read_text(encoding="utf-8")
    if path.suffix == ".ipynb":
        nb = json.loads(raw)
        raw = "\n".join("".join(c["source"]) if isinstance(c["source"], list) else c["source"]
                        for c in nb["cells"])
    elif path.suffix == ".html":
        raw = html_lib.unescape(re.sub(r"<[^>]+>", "", raw))
    return " ".join(raw.split())


def _found(html: Path) -> dict[str, list[str]]:
    files = [*(html / "chapters" / "exercises").glob("*.html"),
             *(html / "_sources" / "chapters" / "exercises").glob("*.ipynb"), html / "searchindex.js"]
    lines = _solution_lines()
    return {str(f.relative_to(html)): sorted(line for line in lines if line in _text(f)) for f in files}


@pytest.fixture(scope="module")
def student_book(built_book, tmp_path_factory):
    src = stage_student_edition(ROOT, tmp_path_factory.mktemp("edition") / "src")
    out = tmp_path_factory.mktemp("student-book")
    command = [str(Path(sys.executable).with_name("jupyter-book")), "build", str(src),
               "--path-output", str(out), *jupyter_book_flags()]
    proc = subprocess.run(command, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0 and "build succeeded" in proc.stdout, proc.stdout[-3000:]
    assert not re.search(r"(WARNING|ERROR):", proc.stdout + proc.stderr), proc.stdout[-3000:]
    return out / "_build" / "html"


def test_there_are_solution_lines_to_look_for():
    assert len(_solution_lines()) >= 30


def test_the_instructor_edition_shows_the_solutions(built_book):
    found = _found(built_book.html)
    pages = {k: v for k, v in found.items() if k.endswith(".html") and "_sources" not in k}
    assert all(pages.values()), pages


def test_no_line_of_a_solution_is_in_the_student_edition(student_book):
    found = _found(student_book)
    assert len(found) == 2 * len(NOTEBOOKS) + 1
    assert not any(found.values()), {k: v[:3] for k, v in found.items() if v}


def test_student_exercise_pages_show_no_outputs(student_book):
    for page in (student_book / "chapters" / "exercises").glob("*.html"):
        text = page.read_text(encoding="utf-8")
        assert 'class="cell_output' not in text and "public checks passed" not in text, page.name
        assert "raise NotImplementedError" in html_lib.unescape(re.sub(r"<[^>]+>", "", text))


def test_student_launch_buttons_open_the_student_notebooks(student_book):
    for page in (student_book / "chapters" / "exercises").glob("*.html"):
        text = page.read_text(encoding="utf-8")
        launches = re.findall(r'href="(https://(?:mybinder|colab)[^"]+)"', text)
        assert launches and all(f"editions/student/{page.stem}.ipynb" in u for u in launches), launches
        assert f"_sources/chapters/exercises/{page.stem}.ipynb" in text


def test_the_chapters_are_the_same_in_both_editions(built_book, student_book):
    for name in ("chapters/01_pendulum.html", "chapters/05_policy_gradient.html"):
        strip = re.compile(r"<[^>]+>")
        assert strip.sub("", (student_book / name).read_text()) == strip.sub(
            "", (built_book.html / name).read_text())


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_the_committed_student_copies_are_up_to_date(path):
    """``make student`` writes ``editions/student``; the launch buttons open those files."""
    expected = nbformat.writes(student_notebook(nbformat.read(path, as_version=4)))
    committed = ROOT / STUDENT_COPIES / path.name
    assert committed.read_text(encoding="utf-8").rstrip() == expected.rstrip(), (
        f"{committed} is stale: run make student")


def test_staging_refuses_the_book_itself_as_destination(tmp_path):
    with pytest.raises(ValueError, match="dest"):
        stage_student_edition(ROOT, ROOT)
    with pytest.raises(ValueError, match="root"):
        stage_student_edition(tmp_path, tmp_path / "out")


def test_an_edition_staged_under_the_build_folder_does_not_contain_itself(tmp_path):
    root = tmp_path / "book"
    (root / "chapters" / "exercises").mkdir(parents=True)
    (root / "_config.yml").write_text("execute:\n  cache: _build/.jupyter_cache\n")
    (root / "_build" / "vendor" / "mathjax").mkdir(parents=True)
    dest = stage_student_edition(root, root / "_build" / "editions" / "student")
    linked = {p.name: p.resolve() for p in (dest / "_build").iterdir()}
    assert linked == {".jupyter_cache": root / "_build" / ".jupyter_cache", "vendor": root / "_build" / "vendor"}
    walked = [folder for folder, _, _ in os.walk(dest, followlinks=True)]
    assert len(walked) < 20 and not any(Path(f).resolve() == dest for f in walked[1:])
