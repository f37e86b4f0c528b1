"""Serve the built book on 127.0.0.1, drive headless Chromium over it, print it to PDF.

Used by the browser tests (``tests/test_browser.py``) and by ``make pdf``::

    python tests/browser_utils.py pdf _build/html _build/book.pdf

The browser is Debian's Chromium with its ChromeDriver (``/usr/bin/chromium`` and
``/usr/bin/chromedriver``; override with the environment variables ``CHROMIUM`` and
``CHROMEDRIVER``). It resolves no host name but 127.0.0.1, so a page that needs the network
(a CDN script, a web font) fails the way it fails for a reader who is offline.
"""

from __future__ import annotations

import argparse
import base64
import contextlib
import functools
import html.parser
import http.server
import io
import os
import re
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import yaml

BOOK_ROOT = Path(__file__).resolve().parents[1]

#: Folders of the built HTML that hold assets, not pages.
ASSET_DIRS = frozenset({"_static", "_sources", "_images", "_sphinx_design_static", "reports"})
#: Pages Sphinx writes for every book that hold no text of the book.
GENERATED_PAGES = frozenset({"genindex.html", "search.html"})

_REDIRECT = re.compile(r'<meta\s+http-equiv="refresh"', re.IGNORECASE)


def makefile_variable(name: str, book_root: Path = BOOK_ROOT) -> str:
    """Return the value the book's Makefile gives ``name`` (``NAME := value``)."""
    makefile = book_root / "Makefile"
    match = re.search(rf"^{re.escape(name)}\s*:?=\s*(.*?)\s*$", makefile.read_text(encoding="utf8"), re.M)
    if match is None:
        raise ValueError(f"{makefile}: no {name} variable")
    return match.group(1)


#: The MathJax the book serves (pinned in the Makefile, installed from npm).
MATHJAX_VERSION = makefile_variable("MATHJAX_VERSION")


# ----------------------------------------------------------------------------- the book


def toc_docnames(book_root: Path = BOOK_ROOT) -> list[str]:
    """Return the documents of ``_toc.yml`` in reading order, without suffixes.

    Parameters
    ----------
    book_root
        Folder holding ``_toc.yml``.

    Returns
    -------
    list of str
        Document names such as ``"intro"`` or ``"chapters/01_pendulum"``: the root first,
        then every ``file`` entry of the parts, chapters and sections, depth first.
    """
    toc = yaml.safe_load((book_root / "_toc.yml").read_text(encoding="utf8"))
    if not isinstance(toc, dict) or "root" not in toc:
        raise ValueError(f"{book_root / '_toc.yml'}: expected a mapping with a 'root' entry")
    names = [_strip_suffix(toc["root"])]

    def walk(entries: list[dict]) -> None:
        for entry in entries:
            if "glob" in entry:
                raise ValueError(f"_toc.yml: glob entries are not supported here: {entry}")
            if "file" in entry:
                names.append(_strip_suffix(entry["file"]))
            for key in ("parts", "chapters", "sections"):
                walk(entry.get(key, []))

    walk([toc])
    return names


def _strip_suffix(name: str) -> str:
    return re.sub(r"\.(md|ipynb|rst)$", "", str(name))


def toc_source(docname: str, book_root: Path = BOOK_ROOT) -> Path:
    """Return the source file of ``docname`` (``.md``, ``.ipynb`` or ``.rst``)."""
    for suffix in (".md", ".ipynb", ".rst"):
        path = book_root / f"{docname}{suffix}"
        if path.exists():
            return path
    raise FileNotFoundError(f"no source for {docname!r} under {book_root}")


def built_pages(html_dir: Path) -> list[str]:
    """Return every page of the built book, as paths relative to ``html_dir``.

    Every ``.html`` file counts except the asset folders (``_static``, ``_sources``, ...),
    the general index and the search page, and redirect stubs (such as the ``index.html``
    that points at the root document). Domain indices that extensions write (sphinx-proof's
    ``prf-prf.html``) count: readers reach them.
    """
    pages = []
    for path in sorted(html_dir.rglob("*.html")):
        rel = path.relative_to(html_dir)
        if rel.parts[0] in ASSET_DIRS or rel.as_posix() in GENERATED_PAGES:
            continue
        if _REDIRECT.search(path.read_text(encoding="utf8", errors="replace")[:2000]):
            continue
        pages.append(rel.as_posix())
    return pages


class _TitleParser(html.parser.HTMLParser):
    """Collect the text of the first ``<h1>`` inside ``<main>``, without its header link."""

    def __init__(self) -> None:
        super().__init__()
        self.in_main = self.in_h1 = self.done = False
        self.skip = 0
        self.parts: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        classes = (dict(attrs).get("class") or "").split()
        if tag == "main":
            self.in_main = True
        elif tag == "h1" and self.in_main and not self.done:
            self.in_h1 = True
        elif self.in_h1 and ("headerlink" in classes or tag in {"script", "style"}):
            self.skip += 1

    def handle_endtag(self, tag: str) -> None:
        if self.in_h1 and self.skip and tag in {"a", "script", "style"}:
            self.skip -= 1
        elif tag == "h1" and self.in_h1:
            self.in_h1, self.done = False, True

    def handle_data(self, data: str) -> None:
        if self.in_h1 and not self.skip:
            self.parts.append(data)


def page_title(html_file: Path) -> str:
    """Return the text of the page's first heading (its chapter title)."""
    parser = _TitleParser()
    parser.feed(html_file.read_text(encoding="utf8"))
    return " ".join("".join(parser.parts).split())


# ----------------------------------------------------------------------------- serving


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: object) -> None:  # noqa: A002
        pass


@contextlib.contextmanager
def serve(directory: Path) -> Iterator[str]:
    """Serve ``directory`` over HTTP on 127.0.0.1 at a free port; yield its base URL."""
    handler = functools.partial(_QuietHandler, directory=str(directory))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_port}/"
    finally:
        server.shutdown()
        server.server_close()
        thread.join()


# ----------------------------------------------------------------------------- the browser

CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
CHROMEDRIVER = os.environ.get("CHROMEDRIVER", "/usr/bin/chromedriver")
DESKTOP = (1280, 900)
PHONE = (390, 844)


def chromium(window: tuple[int, int] = DESKTOP):
    """Start headless Chromium with its console log recorded and the network cut off.

    Headless Chromium opens no window narrower than 500 px, whatever ``window`` asks for;
    for a phone's 390 px start it at ``DESKTOP`` and call :func:`resize` with ``PHONE``.

    Returns
    -------
    selenium.webdriver.Chrome
        The caller quits it.
    """
    missing = [p for p in (CHROMIUM, CHROMEDRIVER) if not Path(p).exists()]
    if missing:
        raise RuntimeError(
            f"not found: {', '.join(missing)}. Install Debian's browser and its driver "
            "(apt-get install chromium chromium-driver; make test does this) or set CHROMIUM "
            "and CHROMEDRIVER."
        )
    os.environ.setdefault("SE_OFFLINE", "true")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for arg in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--disable-background-networking",
        "--disable-extensions",
        "--disable-component-update",
        "--no-first-run",
        "--hide-scrollbars",
        "--force-device-scale-factor=1",
        "--lang=en-US",
        f"--window-size={window[0]},{window[1]}",
        # Offline: every host name but 127.0.0.1 fails to resolve.
        "--host-resolver-rules=MAP * ~NOTFOUND , EXCLUDE 127.0.0.1",
    ):
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(options=options, service=Service(CHROMEDRIVER))
    driver.set_page_load_timeout(60)
    driver.set_script_timeout(60)
    return driver


_WAIT_READY = """
const done = arguments[arguments.length - 1];
const started = Date.now();
const usesMathJax = !!document.querySelector('script[src*="mathjax"]');
(function poll() {
  if (Date.now() - started > 30000) { done({mathjax: 'timeout'}); return; }
  if (document.readyState !== 'complete') { setTimeout(poll, 25); return; }
  if (!usesMathJax) { done({mathjax: null}); return; }
  if (window.MathJax && MathJax.startup && MathJax.startup.promise) {
    MathJax.startup.promise.then(
      () => done({mathjax: MathJax.version}),
      (e) => done({mathjax: MathJax.version, error: String(e)}));
  } else { setTimeout(poll, 25); }
})();
"""


def open_page(driver, url: str) -> dict:
    """Load ``url`` and wait until the page and MathJax (if the page loads it) are done.

    Returns
    -------
    dict
        ``{"mathjax": version or None, ...}``; ``mathjax`` is ``"timeout"`` when MathJax
        never finished, and ``error`` holds a rejected typesetting promise.
    """
    driver.get(url)
    return driver.execute_async_script(_WAIT_READY)


_WAIT_IMAGES = """
const done = arguments[arguments.length - 1];
const images = [...document.images];
images.forEach((img) => { img.loading = 'eager'; });
const started = Date.now();
(function poll() {
  if (images.every((img) => img.complete) || Date.now() - started > 10000) { done(); return; }
  setTimeout(poll, 25);
})();
"""


def wait_for_images(driver) -> None:
    """Make every image load now (lazy ones too) and wait, at most 10 s, until all are done."""
    driver.execute_async_script(_WAIT_IMAGES)


_WAIT_ANIMATIONS = """
const done = arguments[arguments.length - 1];
const started = Date.now();
(function poll() {
  const running = document.getAnimations().some((a) => a.playState === 'running');
  if (!running || Date.now() - started > 2000) { done(); return; }
  setTimeout(poll, 25);
})();
"""


_WAIT_MATH_REFLOW = """
const done = arguments[arguments.length - 1];
const started = Date.now();
(function poll() {
  const state = window.bookMathReflow;
  const settled = !state || !window.MathJax || (!state.pending && state.width === window.innerWidth);
  if (settled || Date.now() - started > 10000) { done(settled); return; }
  setTimeout(poll, 25);
})();
"""


def resize(driver, window: tuple[int, int]) -> None:
    """Set the window size; wait (at most 2 s) for the layout's transitions to end and (at most
    10 s) for MathJax to re-break the displayed formulas for the new width
    (``_ext/static/formula_reflow.js``)."""
    driver.set_window_size(*window)
    driver.execute_async_script(_WAIT_ANIMATIONS)
    if not driver.execute_async_script(_WAIT_MATH_REFLOW):
        raise RuntimeError(f"MathJax did not re-break the formulas within 10 s of resizing to {window}")


def heading(driver) -> str:
    """Return the text of the page's first ``<h1>`` in ``<main>``, without its header link."""
    return driver.execute_script(
        """
        const h1 = document.querySelector('main h1');
        if (!h1) return '';
        const c = h1.cloneNode(true);
        c.querySelectorAll('.headerlink').forEach((e) => e.remove());
        return c.textContent.replace(/\\s+/g, ' ').trim();
        """
    )


# ----------------------------------------------------------------------------- PDF


def print_page(driver) -> bytes:
    """Print the page the browser shows to PDF (A4, 1.5 cm margins, with backgrounds)."""
    from selenium.webdriver.common.print_page_options import PrintOptions

    options = PrintOptions()
    options.page_width, options.page_height = 21.0, 29.7
    options.margin_top = options.margin_bottom = 1.5
    options.margin_left = options.margin_right = 1.5
    options.background = True
    return base64.b64decode(driver.print_page(options))


def merge_pdf(parts: list[tuple[str, bytes]], out: Path) -> list[tuple[str, int]]:
    """Join printed pages into one PDF file, with one bookmark per part.

    Parameters
    ----------
    parts
        ``(title, pdf bytes)`` of each book page, in reading order.
    out
        The PDF file to write.

    Returns
    -------
    list of (str, int)
        Each part's title and the number of its first PDF page (counting from 0).
    """
    from pypdf import PdfReader, PdfWriter

    writer = PdfWriter()
    starts = []
    for title, data in parts:
        start = len(writer.pages)
        writer.append(PdfReader(io.BytesIO(data)))
        writer.add_outline_item(title=title, page_number=start)
        starts.append((title, start))
    writer.add_metadata({"/Title": _book_title()})
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("wb") as fh:
        writer.write(fh)
    return starts


def print_pdf(driver, base_url: str, pages: list[str], out: Path) -> list[tuple[str, int]]:
    """Print ``pages`` (paths below ``base_url``) to one PDF file, in the given order.

    Each page is printed once MathJax has typeset it and its images have loaded; see
    :func:`merge_pdf` for what is returned.
    """
    parts = []
    for page in pages:
        state = open_page(driver, base_url + page)
        if state.get("mathjax") == "timeout" or "error" in state:
            raise RuntimeError(f"{page}: MathJax did not finish typesetting: {state}")
        wait_for_images(driver)
        parts.append((heading(driver) or driver.title, print_page(driver)))
    return merge_pdf(parts, out)


def _book_title() -> str:
    config = yaml.safe_load((BOOK_ROOT / "_config.yml").read_text(encoding="utf8"))
    return str(config.get("title", ""))


def book_pdf(html_dir: Path, out: Path, book_root: Path = BOOK_ROOT) -> int:
    """Print every page of the built book at ``html_dir`` in table-of-contents order.

    Returns
    -------
    int
        The number of pages of the PDF written to ``out``.
    """
    from pypdf import PdfReader

    pages = [f"{name}.html" for name in toc_docnames(book_root)]
    absent = [p for p in pages if not (html_dir / p).exists()]
    if absent:
        raise FileNotFoundError(f"not in the built book at {html_dir}: {', '.join(absent)}")
    with serve(html_dir) as base_url:
        driver = chromium()
        try:
            print_pdf(driver, base_url, pages, out)
        finally:
            driver.quit()
    return len(PdfReader(out).pages)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    pdf = sub.add_parser("pdf", help="print the built book to one PDF file, in TOC order")
    pdf.add_argument("html_dir", type=Path, help="the built HTML, e.g. _build/html")
    pdf.add_argument("out", type=Path, help="the PDF file to write, e.g. _build/book.pdf")
    args = parser.parse_args(argv)
    count = book_pdf(args.html_dir, args.out)
    print(f"Wrote {args.out.resolve()} ({count} pages).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
