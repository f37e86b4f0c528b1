"""Print the built book to one PDF file that reads like a book.

``make pdf`` runs::

    python tests/book_pdf.py _build/html _build/book.pdf

Headless Chromium (:mod:`browser_utils`) prints every page of the table of contents, in order,
through the DevTools command ``Page.printToPDF``: A4, the book's title and the chapter's title
at the head of every page, the page number at its foot, numbered through the whole book.
``_ext/static/book_html.css`` holds the print styles (no buttons, toggles, sidebars or search
field; hidden code cells print their output only; short blocks kept whole, marked by
``_ext/static/book_print.js``). pypdf then puts a table of contents with the page numbers in
front, joins the chapters and adds bookmarks: one per chapter, one per section below it (found
in the text of the pages, which Poppler's ``pdftotext`` reads, so ``make pdf`` needs poppler-utils).
The PDF opens with the bookmarks shown.

Chromium numbers the pages of each print from one, so a chapter that starts on page ``n`` is
printed after ``n - 1`` empty pages put in front of it, and only its own pages are kept
(``pageRanges``); the footer's number is then the page's number in the book.
"""

from __future__ import annotations

import argparse
import base64
import html
import io
import re
import sys
import unicodedata
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import quote

import yaml
from browser_utils import (
    BOOK_ROOT,
    chromium,
    heading,
    open_page,
    serve,
    toc_docnames,
    wait_for_images,
)
from pdf_pages import page_texts

#: A4 in inches, and the margins in centimetres (head and foot hold the header and footer).
PAPER_INCHES = (8.27, 11.69)
MARGINS_CM = {"top": 2.0, "bottom": 2.0, "left": 1.5, "right": 1.5}
CM_PER_INCH = 2.54
CSS_PX_PER_CM = 96 / CM_PER_INCH

_TEMPLATE_STYLE = (
    "font-family: 'DejaVu Sans', sans-serif; font-size: 8pt; color: #555; width: 100%;"
    f" margin: 0 {MARGINS_CM['left']}cm;"
)


def content_box_css_px() -> tuple[float, float]:
    """Width and height of a printed page's content area, in CSS pixels (96 per inch)."""
    width = PAPER_INCHES[0] * CM_PER_INCH - MARGINS_CM["left"] - MARGINS_CM["right"]
    height = PAPER_INCHES[1] * CM_PER_INCH - MARGINS_CM["top"] - MARGINS_CM["bottom"]
    return width * CSS_PX_PER_CM, height * CSS_PX_PER_CM


def header_template(book: str, chapter: str) -> str:
    """The head of every page: the book's title on the left, the chapter's on the right."""
    return (
        f'<div style="{_TEMPLATE_STYLE} display: flex; justify-content: space-between;">'
        f"<span>{html.escape(book)}</span><span>{html.escape(chapter)}</span></div>"
    )


def footer_template() -> str:
    """The foot of every page: its number, centred."""
    return f'<div style="{_TEMPLATE_STYLE} text-align: center;"><span class="pageNumber"></span></div>'


_ADD_BLANK_PAGES = """
const n = arguments[0];
const spacer = document.createElement('div');
spacer.id = 'book-pdf-blank-pages';
for (let i = 0; i < n; i++) {
  const page = document.createElement('div');
  page.style.cssText = 'break-after: page; height: 1px;';
  spacer.appendChild(page);
}
document.body.prepend(spacer);
"""
_REMOVE_BLANK_PAGES = "document.getElementById('book-pdf-blank-pages')?.remove();"
_MARK_SHORT_BLOCKS = "return window.bookPrint ? window.bookPrint.markShortBlocks(arguments[0], arguments[1]) : null;"


def print_to_pdf(driver, book: str, chapter: str, first_page: int = 1) -> bytes:
    """Print the page the browser shows, its pages numbered from ``first_page``.

    Parameters
    ----------
    driver
        A Chromium WebDriver showing a page of the book (or any page).
    book, chapter
        The titles the header shows.
    first_page
        The number the footer gives the first printed page (>= 1).

    Returns
    -------
    bytes
        The PDF.
    """
    if first_page < 1:
        raise ValueError(f"first_page must be >= 1, got {first_page}")
    width, height = content_box_css_px()
    driver.execute_cdp_cmd("Emulation.setEmulatedMedia", {"media": "print"})
    try:
        driver.execute_script(_MARK_SHORT_BLOCKS, height, width)
    finally:
        driver.execute_cdp_cmd("Emulation.setEmulatedMedia", {"media": ""})
    if first_page > 1:
        driver.execute_script(_ADD_BLANK_PAGES, first_page - 1)
    inches = {k: v / CM_PER_INCH for k, v in MARGINS_CM.items()}
    params = {
        "paperWidth": PAPER_INCHES[0], "paperHeight": PAPER_INCHES[1],
        "marginTop": inches["top"], "marginBottom": inches["bottom"],
        "marginLeft": inches["left"], "marginRight": inches["right"],
        "printBackground": True, "displayHeaderFooter": True,
        "headerTemplate": header_template(book, chapter), "footerTemplate": footer_template(),
        "pageRanges": f"{first_page}-" if first_page > 1 else "",
    }
    try:
        data = driver.execute_cdp_cmd("Page.printToPDF", params)["data"]
    finally:
        if first_page > 1:
            driver.execute_script(_REMOVE_BLANK_PAGES)
    return base64.b64decode(data)


_SECTIONS = """
return [...document.querySelectorAll('main section > h2')].map((h) => {
  const c = h.cloneNode(true);
  c.querySelectorAll('.headerlink').forEach((e) => e.remove());
  return c.textContent.replace(/\\s+/g, ' ').trim();
}).filter((t) => t);
"""


@dataclass
class Chapter:
    """One page of the book as printed: its title, sections, PDF and first page number."""

    docname: str
    title: str
    pdf: bytes = b""
    first_page: int = 1
    sections: list[str] = field(default_factory=list)

    @property
    def page_count(self) -> int:
        from pypdf import PdfReader

        return len(PdfReader(io.BytesIO(self.pdf)).pages)


def toc_parts(book_root: Path = BOOK_ROOT) -> list[tuple[str, list[str]]]:
    """The parts of ``_toc.yml``: ``(caption, docnames)``, the root first under the caption ``""``."""
    toc = yaml.safe_load((book_root / "_toc.yml").read_text(encoding="utf8"))
    order = toc_docnames(book_root)
    parts: list[tuple[str, list[str]]] = [("", order[:1])]
    seen = set(order[:1])
    for part in toc.get("parts", []):
        names = [d for d in order if d not in seen and d in _files(part)]
        seen.update(names)
        parts.append((str(part.get("caption", "")), names))
    rest = [d for d in order if d not in seen]
    if rest:
        parts.append(("", rest))
    return parts


def _files(entry: dict) -> set[str]:
    found = {re.sub(r"\.(md|ipynb|rst)$", "", str(entry["file"]))} if "file" in entry else set()
    for key in ("chapters", "sections"):
        for child in entry.get(key, []):
            found |= _files(child)
    return found


def contents_html(book: str, parts: list[tuple[str, list[Chapter]]]) -> str:
    """The table of contents as a page of HTML: each part's caption, each chapter's title and page."""
    rows = []
    for caption, chapters in parts:
        if caption:
            rows.append(f'<h2>{html.escape(caption)}</h2>')
        rows += [
            f'<p class="entry"><span class="title">{html.escape(c.title)}</span>'
            f'<span class="dots"></span><span class="page">{c.first_page}</span></p>'
            for c in chapters
        ]
    style = """
      body { font-family: 'DejaVu Sans', sans-serif; font-size: 11pt; margin: 0; }
      h1 { font-size: 22pt; font-weight: 500; margin: 0 0 0.4em; }
      p.subtitle { font-size: 14pt; color: #444; margin: 0 0 1.2em; }
      h2 { font-size: 12pt; margin: 1.1em 0 0.3em; }
      p.entry { display: flex; margin: 0.25em 0; }
      p.entry .dots { flex: 1; border-bottom: 1px dotted #777; margin: 0 0.4em 0.3em; }
    """
    return (
        f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(book)}</title>"
        f"<style>{style}</style></head><body><h1>{html.escape(book)}</h1><p class='subtitle'>Contents</p>"
        + "".join(rows) + "</body></html>"
    )


def _normalized(text: str) -> str:
    return re.sub(r"[^0-9a-z]+", "", unicodedata.normalize("NFKC", text).lower())


def section_pages(page_texts: list[str], sections: list[str]) -> list[int | None]:
    """For each section title, the page of a chapter (from 0) where it first appears.

    ``page_texts`` holds the text of each of the chapter's pages. Sections are looked for in
    order, each at or after the page of the one before; ``None`` for a title that is not found.
    """
    texts = [_normalized(text) for text in page_texts]
    found: list[int | None] = []
    start = 0
    for title in sections:
        key = _normalized(title)
        page = next((i for i in range(start, len(texts)) if key and key in texts[i]), None)
        found.append(page)
        if page is not None:
            start = page
    return found


def book_title(book_root: Path = BOOK_ROOT) -> str:
    config = yaml.safe_load((book_root / "_config.yml").read_text(encoding="utf8"))
    return str(config.get("title", ""))


def print_chapter(driver, docname: str, book: str, first_page: int) -> Chapter:
    """Print the page of ``docname`` that the browser shows, typeset, its pages numbered from ``first_page``."""
    chapter = Chapter(docname, heading(driver) or driver.title, sections=driver.execute_script(_SECTIONS))
    chapter.first_page = first_page
    chapter.pdf = print_to_pdf(driver, book, chapter.title, first_page)
    return chapter


def print_chapters(driver, base_url: str, docnames: list[str], book: str, first_page: int) -> list[Chapter]:
    """Open and print every page of ``docnames`` in order, numbering pages from ``first_page``."""
    chapters = []
    number = first_page
    for docname in docnames:
        open_typeset(driver, f"{base_url}{docname}.html")
        chapter = print_chapter(driver, docname, book, number)
        number += chapter.page_count
        chapters.append(chapter)
    return chapters


def open_typeset(driver, url: str) -> None:
    """Open ``url`` and wait until MathJax has typeset it and its images have loaded."""
    state = open_page(driver, url)
    if state.get("mathjax") == "timeout" or "error" in state:
        raise RuntimeError(f"{url}: MathJax did not finish typesetting: {state}")
    wait_for_images(driver)


def renumber(driver, base_url: str, chapters: list[Chapter], book: str, first_page: int) -> None:
    """Print the chapters again if they do not start at ``first_page`` (the contents ran longer)."""
    if chapters and chapters[0].first_page != first_page:
        chapters[:] = print_chapters(driver, base_url, [c.docname for c in chapters], book, first_page)


def print_contents(driver, book: str, parts: list[tuple[str, list[Chapter]]]) -> bytes:
    driver.get("data:text/html;charset=utf-8," + quote(contents_html(book, parts)))
    return print_to_pdf(driver, book, "Contents", 1)


def join(contents: bytes, chapters: list[Chapter], book: str, out: Path) -> list[str]:
    """Write the contents, then every chapter, with one bookmark per chapter and per section.

    Returns
    -------
    list of str
        The text of every page written, in order (:func:`pdf_pages.page_texts`; read once, for
        the section bookmarks).
    """
    from pypdf import PdfReader, PdfWriter

    writer = PdfWriter()
    writer.append(PdfReader(io.BytesIO(contents)))
    writer.add_outline_item(title="Contents", page_number=0)
    texts = page_texts(contents)
    for chapter in chapters:
        start = len(writer.pages)
        writer.append(PdfReader(io.BytesIO(chapter.pdf)))
        chapter_texts = page_texts(chapter.pdf)
        if len(chapter_texts) != len(writer.pages) - start:
            raise RuntimeError(f"{chapter.docname}: pdftotext read {len(chapter_texts)} pages of "
                               f"{len(writer.pages) - start}")
        texts += chapter_texts
        parent = writer.add_outline_item(title=chapter.title, page_number=start)
        for title, page in zip(chapter.sections, section_pages(chapter_texts, chapter.sections), strict=True):
            if page is not None:
                writer.add_outline_item(title=title, page_number=start + page, parent=parent)
    writer.add_metadata({"/Title": book})
    writer.page_mode = "/UseOutlines"
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("wb") as fh:
        writer.write(fh)
    return texts


def print_book(
    driver, base_url: str, docnames: list[str], out: Path, book_root: Path = BOOK_ROOT
) -> tuple[list[Chapter], list[str]]:
    """Print ``docnames`` (in order) below ``base_url`` into one PDF at ``out``, contents first.

    Returns
    -------
    chapters : list of Chapter
        Each printed page of the book, with the number of its first PDF page (counting the
        contents' pages, from 1).
    texts : list of str
        The text of every page of the PDF, in order.
    """
    book = book_title(book_root)
    chapters = print_chapters(driver, base_url, docnames, book, first_page=2)
    front = print_front(driver, base_url, chapters, book_root)
    return chapters, join(front, chapters, book, out)


def print_front(driver, base_url: str, chapters: list[Chapter], book_root: Path = BOOK_ROOT) -> bytes:
    """The contents of ``chapters`` (printed from page 2 on), as a PDF to put in front of them.

    If the contents take more than one page, the chapters are opened and printed again in place,
    numbered after them, and the contents printed anew.
    """
    from pypdf import PdfReader

    book = book_title(book_root)

    def contents() -> bytes:
        by_name = {c.docname: c for c in chapters}
        parts = [(caption, [by_name[d] for d in names if d in by_name]) for caption, names in toc_parts(book_root)]
        return print_contents(driver, book, parts)

    front = contents()
    length = len(PdfReader(io.BytesIO(front)).pages)
    if length != 1:
        renumber(driver, base_url, chapters, book, first_page=length + 1)
        front = contents()
    return front


def book_pdf(html_dir: Path, out: Path, book_root: Path = BOOK_ROOT) -> int:
    """Print every page of the built book at ``html_dir`` in table-of-contents order.

    Returns
    -------
    int
        The number of pages of the PDF written to ``out``.
    """
    from pypdf import PdfReader

    docnames = toc_docnames(book_root)
    absent = [d for d in docnames if not (html_dir / f"{d}.html").exists()]
    if absent:
        raise FileNotFoundError(f"not in the built book at {html_dir}: {', '.join(absent)}")
    with serve(html_dir) as base_url:
        driver = chromium()
        try:
            print_book(driver, base_url, docnames, out, book_root)
        finally:
            driver.quit()
    return len(PdfReader(out).pages)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("html_dir", type=Path, help="the built HTML, e.g. _build/html")
    parser.add_argument("out", type=Path, help="the PDF file to write, e.g. _build/book.pdf")
    args = parser.parse_args(argv)
    count = book_pdf(args.html_dir, args.out)
    print(f"Wrote {args.out.resolve()} ({count} pages).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
