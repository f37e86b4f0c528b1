"""The built book in a real browser, the way a reader meets it.

One headless Chromium, with no network but 127.0.0.1, visits every page of the strict build
(served by ``http.server``) once (:func:`book_visit.visit`) and records what a reader would run
into: console errors, formulas MathJax left as TeX, images that do not load or have no alt
text, cell outputs that show a traceback, solution toggles that do not open and close, and the
axe-core accessibility report. Each test below then judges one of these over all pages. A
screenshot of each page's first screen goes to ``_build/screenshots/``, and one at a phone's
width (390 px) to ``_build/screenshots/phone/``.
"""

from __future__ import annotations

import re
import time
import unicodedata
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest
from book_pdf import MARGINS_CM, Chapter, book_title, join, print_chapter, print_chapters, print_front
from book_visit import SCREENSHOTS, PageReport, screenshot_name, severe, visit
from browser_utils import (
    DESKTOP,
    MATHJAX_VERSION,
    built_pages,
    chromium,
    open_page,
    page_title,
    serve,
    toc_source,
)
from pdf_pages import pdf_layout


@pytest.fixture(scope="session")
def book_url(built_book):
    with serve(built_book.html) as url:
        yield url


@pytest.fixture(scope="session")
def browser():
    driver = chromium(DESKTOP)
    yield driver
    driver.quit()


class _Printer:
    """Prints each page of the table of contents as its visit leaves it at the desktop width.

    The pages must be visited in the order of the table of contents: each is numbered on from
    the page before (:func:`book_pdf.print_chapter`), the first from page 2, after the contents.
    """

    def __init__(self, book: str) -> None:
        self.book = book
        self.chapters: list[Chapter] = []

    def at_desktop(self, docname: str):
        def print_page(driver) -> None:
            last = self.chapters[-1] if self.chapters else None
            number = last.first_page + last.page_count if last else 2
            self.chapters.append(print_chapter(driver, docname, self.book, number))

        return print_page


def _in_reading_order(pages: list[str], docnames: list[str]) -> list[str]:
    """The pages of the table of contents in its order, then the others in theirs."""
    toc = [f"{d}.html" for d in docnames if f"{d}.html" in pages]
    return toc + [p for p in pages if p not in toc]


@pytest.fixture(scope="session")
def visits(built_book, book_url, browser, summary, tmp_path_factory):
    """Visit every built page once (:func:`book_visit.visit`) and record everything the tests
    below and those of the animated figures (``test_browser_animation.py``) judge.

    The book's PDF is printed on the way: each page of the table of contents as its visit
    leaves it at the desktop width, so that no page is opened and typeset twice; then the
    contents. The PDF is written and its text and page images read in a thread (``printing``),
    while the tests go on.
    """
    pages = built_pages(built_book.html)
    assert pages, "the build produced no pages"
    printer = _Printer(book_title())
    docnames = set(built_book.docnames)
    found = {}
    for page in _in_reading_order(pages, built_book.docnames):
        docname = page.removesuffix(".html")
        at_desktop = printer.at_desktop(docname) if docname in docnames else None
        found[page] = visit(browser, book_url, built_book.html, page, at_desktop)
    found = {page: found[page] for page in pages}
    keep = {screenshot_name(p) for p in pages}
    for old in list(SCREENSHOTS.glob("*.png")) + list(SCREENSHOTS.glob("phone/*.png")):
        if old.name not in keep:
            old.unlink()
    seconds = sum((r.seconds for r in found.values()), Counter())
    spent = ", ".join(f"{k} {v:.1f} s" for k, v in seconds.items())
    summary.append(f"browser: {len(pages)} pages in {sum(seconds.values()):.1f} s ({spent})")
    summary.append(f"screenshots: {SCREENSHOTS}")
    started = time.perf_counter()
    chapters = printer.chapters
    if [c.docname for c in chapters] != built_book.docnames:  # a page was visited before, unprinted
        chapters = print_chapters(browser, book_url, built_book.docnames, printer.book, first_page=2)
    front = print_front(browser, book_url, chapters)
    printed = {"print": seconds["print"], "contents": time.perf_counter() - started}
    out = tmp_path_factory.mktemp("pdf") / "book.pdf"
    with ThreadPoolExecutor(max_workers=1) as pool:
        yield found, pool.submit(_read_print, front, chapters, out, printed)


@pytest.fixture(scope="session")
def reports(visits) -> dict[str, PageReport]:
    """What the visit of every built page found (``visits``)."""
    return visits[0]


def _failures(reports: dict[str, PageReport], check) -> list[str]:
    return [f"{page}: {problem}" for page, r in reports.items() for problem in check(r)]


def test_no_console_errors(reports):
    failures = _failures(reports, lambda r: r.console)
    assert not failures, "JavaScript console errors (SEVERE):\n" + "\n".join(failures)


def test_nothing_is_loaded_from_the_network(reports):
    failures = _failures(reports, lambda r: r.probe["foreign"])
    assert not failures, "resources from outside the book:\n" + "\n".join(failures)


def test_mathjax_rendered_every_formula(reports):
    def check(r: PageReport) -> list[str]:
        p = r.probe
        problems = [f"left as TeX: {u!r}" for u in p["unrendered"]]
        problems += [f"raw TeX in the text: ...{t}..." for t in p["rawTex"]]
        problems += [f"MathJax error: {e}" for e in p["mathErrors"]]
        problems += [f"undefined macro {m}" for m in p["undefinedMacros"]]
        if p["maths"] and r.mathjax in (None, "timeout"):
            problems.append(f"{p['maths']} formulas but MathJax state {r.mathjax!r}")
        if p["maths"] and p["containers"] < p["maths"]:
            problems.append(f"{p['maths']} formulas, {p['containers']} rendered")
        if p["assistive"] < p["containers"]:
            problems.append(f"{p['containers']} formulas, {p['assistive']} with MathML for screen readers"
                            " (the error and macro checks above read it)")
        if r.mathjax not in (None, "timeout") and r.mathjax != MATHJAX_VERSION:
            problems.append(f"expected MathJax {MATHJAX_VERSION} (the Makefile's), got {r.mathjax}")
        return problems

    failures = _failures(reports, check)
    assert not failures, "\n".join(failures)
    assert any(r.probe["maths"] for r in reports.values()), "no page of the book has math"


def test_every_image_loads_and_has_alt_text(reports):
    def check(r: PageReport) -> list[str]:
        problems = []
        for img in r.probe["images"]:
            if not img["complete"] or img["width"] == 0:
                problems.append(f"image does not load: {img['src']}")
            alt = (img["alt"] or "").strip()
            if not alt:
                problems.append(f"no alt text: {img['src']}")
            elif re.search(r"\.(png|jpe?g|svg|gif|webp)$", alt, re.I):
                problems.append(
                    f"alt text is a file name ({alt}): give the figure a description, e.g. "
                    'cell metadata {"mystnb": {"image": {"alt": "..."}}}'
                )
        return problems

    failures = _failures(reports, check)
    assert not failures, "\n".join(failures)


def test_no_cell_output_shows_an_error(reports):
    failures = _failures(reports, lambda r: r.probe["tracebacks"])
    assert not failures, "cell outputs with a traceback or error:\n" + "\n".join(failures)


def _exercise_pages(reports, docnames) -> list[str]:
    """Pages whose source holds a ``{solution}`` directive."""
    pages = []
    for docname in docnames:
        if "{solution}" in toc_source(docname).read_text(encoding="utf8"):
            pages.append(f"{docname}.html")
    return [p for p in pages if p in reports]


def test_solution_toggles_open_and_close(reports, built_book):
    failures = []
    for page in _exercise_pages(reports, built_book.docnames):
        toggles = [t for t in reports[page].toggles if t["kind"] == "toggle"]
        if not toggles:
            failures.append(f"{page}: its source has solutions but the page has no toggle")
    for page, r in reports.items():
        for t in r.toggles:
            if not (t["hidden_at_first"] and t["opens"] and t["closes"]):
                failures.append(f"{page}: {t}")
    assert not failures, "\n".join(failures)


def test_accessibility_axe_finds_no_violation_of_any_impact(reports, summary):
    found, by_rule = [], Counter()
    versions = set()
    for page, r in reports.items():
        if "error" in r.axe:
            found.append(f"{page}: axe failed to run: {r.axe['error']}")
            continue
        versions.add(r.axe["version"])
        for v in r.axe["violations"]:
            found.append(
                f"{page}: [{v['impact']}] {v['id']}: {v['help']} ({v['count']} nodes, e.g. {v['targets']})"
            )
            by_rule[(v["impact"], v["id"])] += v["count"]
    detail = ", ".join(f"{rule} [{impact}] x{n}" for (impact, rule), n in sorted(by_rule.items()))
    summary.append(
        f"axe-core {'/'.join(sorted(versions))}: {len(found)} violations over {len(reports)} pages "
        f"({detail or 'none'})"
    )
    print(summary[-1])
    assert not found, "axe violations:\n" + "\n".join(found)


@pytest.mark.parametrize("width", ["desktop", "phone"])
def test_every_formula_fits_its_column(reports, width):
    """At 1280 px and at 390 px no display formula scrolls sideways or runs past its column,
    and no inline formula runs past its line."""
    failures = _failures(reports, lambda r: [
        f"{'display' if f['display'] else 'inline'} formula {f['width']} px wide in {f['room']} px: {f['text']!r}"
        for f in r.too_wide[width]
    ])
    assert not failures, f"formulas too wide at {width} width:\n" + "\n".join(failures)


def test_screenshots_saved(reports):
    for r in reports.values():
        assert r.screenshot is not None and r.screenshot.stat().st_size > 5000, r.page
        phone = SCREENSHOTS / "phone" / r.screenshot.name
        assert phone.is_file() and phone.stat().st_size > 5000, phone


def _sources_mentioning(word: str, docnames: list[str]) -> list[str]:
    return [f"{d}.html" for d in docnames if word in toc_source(d).read_text(encoding="utf8")]


def test_search_finds_reinforce(browser, book_url, built_book):
    word = "REINFORCE"
    expected = _sources_mentioning(word, built_book.docnames)
    assert expected, f"no page of the book mentions {word} (the intro should)"
    open_page(browser, f"{book_url}search.html?q={word}")
    found = browser.execute_async_script(
        r"""
        const done = arguments[arguments.length - 1];
        const started = Date.now();
        (function poll() {
          const items = [...document.querySelectorAll('#search-results ul.search li a')];
          const status = document.querySelector('#search-results .search-summary, '
                                                 + '#search-results p');
          const finished = status && /finished|did not match/i.test(status.textContent);
          if (finished || Date.now() - started > 20000) {
            done(items.map((a) => new URL(a.href).pathname));
          } else { setTimeout(poll, 50); }
        })();
        """
    )
    console = severe(browser)
    assert not console, console
    hits = {path.lstrip("/") for path in found}
    assert hits, f"the search page found nothing for {word}"
    missing = [page for page in expected if page not in hits]
    assert not missing, f"search for {word} misses {missing}; it found {sorted(hits)}"


def _normalized(text: str) -> str:
    """Lower-case letters and digits only; NFKC first, so that a PDF's ligatures (ﬁ, ﬂ) match."""
    return re.sub(r"[^0-9a-z]+", "", unicodedata.normalize("NFKC", text).lower())


#: Words of the web page's controls that a printed page must not show.
WIDGET_LABELS = (
    "Show code cell", "Hide code cell", "Skip to main content", "Back to top", "Ctrl+K",
    "Color mode", "Toggle navigation", "Launch Binder", "Download source", "Copy to clipboard",
    "Click to show", "Click to hide", "Fullscreen mode", "Print to PDF",
)
#: A frame (a shaded code cell, output or box) may hold this many centimetres of rows without
#: text: its padding and blank lines, and where a box breaks at a page's foot the room left
#: under its last line when the next unbreakable piece (a formula, two lines of a paragraph, a
#: short cell) moved on (the box's shading runs to the foot of the page). A frame whose content
#: all moved to the next page, the fault this guards against, leaves much more.
EMPTY_FRAME_CM = 2.0


@dataclass
class PrintedBook:
    """``make pdf``'s PDF of the strict build, with what the tests read from it.

    ``texts`` holds the text of every page (Poppler's pdftotext, read once, as the pages were written:
    :func:`book_pdf.join`), ``layout`` the measure of every page's image
    (:func:`pdf_pages.pdf_layout`), both for all the tests below.
    """

    path: Path
    chapters: list
    texts: list[str]
    layout: list
    seconds: dict[str, float]


def _read_print(front: bytes, chapters: list[Chapter], out: Path, seconds: dict[str, float]) -> PrintedBook:
    """Write the contents ``front`` and the printed chapters to ``out``; read its text and page images."""
    started = time.perf_counter()
    texts = join(front, chapters, book_title(), out)
    seconds["text"] = time.perf_counter() - started
    started = time.perf_counter()
    layout = pdf_layout(out, MARGINS_CM)
    seconds["page images"] = time.perf_counter() - started
    return PrintedBook(out, chapters, texts, layout, seconds)


@pytest.fixture(scope="session")
def printing(visits):
    """The end of the PDF's printing (:func:`_finish_print`), running in a thread."""
    return visits[1]


@pytest.fixture(scope="session")
def printed_book(printing, summary) -> PrintedBook:
    """``make pdf``'s PDF of the strict build (its pages printed as they were visited)."""
    book = printing.result(timeout=1800)
    summary.append("pdf: " + ", ".join(f"{k} {v:.1f} s" for k, v in book.seconds.items())
                   + " (the pages printed on their visits, the rest in a thread)")
    return book


def test_pdf_follows_the_table_of_contents(printed_book, built_book, summary):
    """Contents first, then every TOC page from a new PDF page, each title in the text, bookmarks in order."""
    from pypdf import PdfReader

    chapters = printed_book.chapters
    reader = PdfReader(printed_book.path)
    count = len(reader.pages)
    assert len(printed_book.texts) == count
    summary.append(f"pdf: {count} pages for {len(chapters)} book pages")
    titles = [page_title(built_book.html / f"{d}.html") for d in built_book.docnames]
    assert all(titles), titles
    assert [c.title for c in chapters] == titles
    starts = [c.first_page for c in chapters]
    assert starts == sorted(set(starts)) and starts[0] >= 2, starts
    assert count == chapters[-1].first_page + chapters[-1].page_count - 1
    pages = [_normalized(text) for text in printed_book.texts]
    for chapter in chapters:
        assert _normalized(chapter.title) in pages[chapter.first_page - 1], f"{chapter.title} not on its first page"
        footer = pages[chapter.first_page - 1]
        assert footer.endswith(str(chapter.first_page)), f"page {chapter.first_page} does not carry its number"
    contents = pages[0]
    assert _normalized("Contents") in contents
    for chapter in chapters:
        assert _normalized(chapter.title) + str(chapter.first_page) in contents, f"contents miss {chapter.title}"
    top = [(item.title, reader.get_destination_page_number(item) + 1)
           for item in reader.outline if not isinstance(item, list)]
    assert top == [("Contents", 1)] + [(c.title, c.first_page) for c in chapters], "bookmarks follow the contents"
    sections = sum(len(item) for item in reader.outline if isinstance(item, list))
    assert sections >= len(chapters), f"only {sections} section bookmarks"
    assert reader.page_mode == "/UseOutlines"


def test_pdf_shows_no_widget(printed_book):
    found = []
    for number, page_text in enumerate(printed_book.texts, start=1):
        text = " ".join(page_text.split())
        found += [f"page {number}: {label!r}" for label in WIDGET_LABELS if label.lower() in text.lower()]
    assert not found, "controls of the web page printed:\n" + "\n".join(found)


def test_pdf_pages_are_full_and_frames_never_empty(printed_book, summary):
    """Every page but a chapter's last (and the contents) is at least a third full; no frame
    holds more than EMPTY_FRAME_CM of rows without text (pdf_pages.py says how both are measured)."""
    chapters, layout = printed_book.chapters, printed_book.layout
    last = {c.first_page + c.page_count - 1 for c in chapters} | {1}
    sparse = [f"page {p.number}: {p.fullness:.0%} full" for p in layout if p.number not in last and p.fullness < 1 / 3]
    empty = [f"page {p.number}: {p.longest_empty_frame:.1f} cm of frame without text"
             for p in layout if p.longest_empty_frame > EMPTY_FRAME_CM]
    inner = [p.fullness for p in layout if p.number not in last]
    summary.append(f"pdf: pages but each chapter's last {min(inner):.0%} to {max(inner):.0%} full "
                   f"(median {sorted(inner)[len(inner) // 2]:.0%}); longest frame without text "
                   f"{max(p.longest_empty_frame for p in layout):.1f} cm")
    assert not sparse, "pages less than a third full:\n" + "\n".join(sparse)
    assert not empty, "frames without text across a page break:\n" + "\n".join(empty)
