"""One visit of one page of the built book in headless Chromium, recording what a reader meets.

A visit (:func:`visit`) loads the page once and records console errors, formulas MathJax left as
TeX, images that do not load or have no alt text, cell outputs that show a traceback, formulas
wider than their column, solution toggles that do not open and close, the axe-core report of
the whole page, and the extent of each animated figure at a phone's width. It saves a screenshot
of the first screen to ``_build/screenshots/`` and one at a phone's width (390 px) to
``_build/screenshots/phone/``.

The tests of the whole book (``test_browser.py``) and of its animated figures
(``test_browser_animation.py``) judge the same visits: :func:`visit` keeps each page's report
for the test session, so a page is loaded, checked with axe and resized once, whichever test
asks first.
"""

from __future__ import annotations

import functools
import glob
import os
import re
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from browser_utils import BOOK_ROOT, DESKTOP, PHONE, heading, open_page, resize, wait_for_images

SCREENSHOTS = BOOK_ROOT / "_build" / "screenshots"


@functools.cache
def axe_source() -> str:
    """The axe-core engine that ``make test`` installs from npm (pinned in the Makefile)."""
    candidates = [os.environ.get("AXE_CORE_JS", "")]
    candidates += sorted(
        glob.glob(str(BOOK_ROOT / "_build/vendor/axe-core-*/node_modules/axe-core/axe.min.js"))
    )
    found = [c for c in candidates if c and Path(c).is_file()]
    if not found:
        pytest.fail(
            "axe-core not installed: run `make test` (it installs axe-core with npm) "
            "or set AXE_CORE_JS to axe.min.js",
            pytrace=False,
        )
    return Path(found[-1]).read_text(encoding="utf8")


# What one visit measures. Math: every .math element must hold a rendered mjx-container and
# no TeX may be left in the text outside code. TeX errors and undefined macros (MathJax's
# noundefined extension prints them in red) count too; CHTML draws glyphs with CSS, so their
# text is read from the assistive MathML that MathJax puts beside each formula.
_PROBE = r"""
const main = document.querySelector('main') || document.body;
const maths = [...main.querySelectorAll('.math')].filter((e) => !e.closest('pre, code'));
const clone = main.cloneNode(true);
clone.querySelectorAll('pre, code, script, style, textarea, mjx-container, .highlight')
  .forEach((e) => e.remove());
const text = clone.textContent;
const rawTex = [];
const patterns = [/\\\(|\\\)|\\\[|\\\]/g, /\$\$/g, /\$[^$\n]{1,200}\$/g,
  /\\(frac|sum|int|mathbb|mathcal|mathrm|begin|end|left|right|theta|sigma|gamma|nabla|pi)\b/g];
for (const re of patterns) {
  for (const m of text.matchAll(re)) {
    rawTex.push(text.slice(Math.max(0, m.index - 30), m.index + 40).replace(/\s+/g, ' '));
  }
}
const mathErrors = [...document.querySelectorAll('mjx-merror, mjx-assistive-mml merror')]
  .map((e) => e.getAttribute('data-mjx-error') || e.textContent);
const undefinedMacros = [...document.querySelectorAll('mjx-assistive-mml mtext[mathcolor="red"]')]
  .map((e) => e.textContent);
const images = [...document.images].map((img) => ({
  src: img.getAttribute('src'), alt: img.getAttribute('alt'), complete: img.complete,
  width: img.naturalWidth}));
const tracebacks = [...new Set([...main.querySelectorAll(
    '.cell_output .traceback, .cell_output .highlight-ipythontb, .cell_output .output.error')]
  .concat([...main.querySelectorAll('.cell_output')]
    .filter((e) => /Traceback \(most recent call last\)/.test(e.textContent)))
  .concat([...main.querySelectorAll('.cell_output .output.stderr')]
    .filter((e) => /(Error|Exception|Warning)\b/.test(e.textContent))))]
  .filter((e, _, all) => !all.some((o) => o !== e && o.contains(e)))
  .map((e) => e.textContent.trim().slice(0, 300));
const foreign = performance.getEntriesByType('resource').map((r) => r.name)
  .filter((n) => !n.startsWith(location.origin) && !n.startsWith('data:'));
return {
  title: document.title, maths: maths.length,
  unrendered: maths.filter((e) => !e.querySelector('mjx-container'))
    .map((e) => e.textContent.trim().slice(0, 80)),
  containers: main.querySelectorAll('mjx-container').length,
  assistive: main.querySelectorAll('mjx-container > mjx-assistive-mml').length,
  rawTex, mathErrors, undefinedMacros, images, tracebacks, foreign,
  toggles: document.querySelectorAll('button.toggle-button').length,
  details: main.querySelectorAll('details').length,
};
"""

# Is the body of a toggled block (an admonition's content, a <details>' content) visible?
_SHOWN = r"""
const el = arguments[0];
const parts = el.tagName === 'DETAILS'
  ? [...el.children].filter((c) => c.tagName !== 'SUMMARY')
  : [...el.children].filter((c) => !c.classList.contains('admonition-title'));
return parts.length > 0 && parts.some(
  (c) => c.checkVisibility({visibilityProperty: true}) && c.getBoundingClientRect().height > 0);
"""

# The whole page is checked; for each violation, besides the first targets, the targets that lie
# in an animated figure (a ``.book-player``), which test_browser_animation.py judges.
_AXE_RUN = r"""
const done = arguments[arguments.length - 1];
const inPlayer = (t) => { const e = document.querySelector(t); return !!(e && e.closest('.book-player')); };
axe.run(document, {resultTypes: ['violations'], reporter: 'no-passes'}).then(
  (r) => done({version: axe.version, violations: r.violations.map((v) => {
    const targets = v.nodes.map((n) => n.target.join(' '));
    return {id: v.id, impact: v.impact, help: v.help, count: v.nodes.length,
            targets: targets.slice(0, 5), playerTargets: targets.filter(inPlayer)};
  })}),
  (e) => done({error: String(e)}));
"""


# Formulas wider than their column. MathJax 4 breaks a display that does not fit into lines
# (displayOverflow: "linebreak", _ext/mathjax_local.py) and breaks it again when the window is
# resized, so a display that still overflows (it scrolls, or runs past the column) is one it
# found no place to break. Text is cut by code points: MathJax 4's text is math-alphanumeric
# characters outside the BMP, which a cut between surrogates would make unreadable.
_TOO_WIDE = r"""
const found = [];
document.querySelectorAll('mjx-container').forEach((el) => {
  if (el.closest('table')) return;
  const display = el.getAttribute('display') === 'true';
  if (!display && el.closest('mjx-container[display="true"]')) return;
  const box = display ? (el.closest('div.math, .cell_output, .output') || el.parentElement)
                      : el.closest('p, li, dd, dt, td, th, figcaption, div');
  const width = display ? el.scrollWidth : el.getBoundingClientRect().width;
  const room = box.getBoundingClientRect().right - el.getBoundingClientRect().left;
  if (width > (display ? box.clientWidth : room) + 2) {
    const text = Array.from(el.textContent || '').slice(0, 80).join('');
    found.push({display, width: Math.round(width), room: Math.round(display ? box.clientWidth : room), text});
  }
});
return found;
"""

# Where the parts of every animated figure end at the current width: the page's and the
# window's width, the right edge of the figure's parts and of its column, the image's width.
_PLAYER_WIDTHS = r"""
const found = {};
document.querySelectorAll('figure.book-player').forEach((figure) => {
  const name = figure.id.replace(/^player-/, '');
  const column = figure.closest('main') || document.body;
  const parts = [...figure.querySelectorAll('img, input, button, .anim-buttons, form, figcaption')]
    .filter((e) => e.getClientRects().length);
  const image = document.getElementById('_anim_img_' + name);
  found[name] = {page: document.documentElement.scrollWidth, window: window.innerWidth,
                 right: Math.max(...parts.map((e) => e.getBoundingClientRect().right)),
                 column: column.getBoundingClientRect().right,
                 image: image ? image.getBoundingClientRect().width : 0};
});
return found;
"""

# Wait (at most 5 s) until the script of every animated figure has made its Animation object.
_WAIT_PLAYERS = r"""
const done = arguments[arguments.length - 1];
const names = [...document.querySelectorAll('figure.book-player')].map((f) => f.id.replace(/^player-/, ''));
const started = Date.now();
(function poll() {
  const missing = names.filter((n) => !window['anim_' + n]);
  if (!missing.length || Date.now() - started > 5000) { done(missing); return; }
  setTimeout(poll, 25);
})();
"""


@dataclass
class PageReport:
    """What one visit of one page found.

    ``players`` holds, for each animated figure of the page, where its parts end at a phone's
    width (:data:`_PLAYER_WIDTHS`), ``players_not_loaded`` the figures whose script made no
    ``Animation`` object within 5 s; ``seconds`` the time of each phase of the visit.
    """

    page: str
    title: str = ""
    mathjax: str | None = None
    probe: dict = field(default_factory=dict)
    console: list[str] = field(default_factory=list)
    toggles: list[dict] = field(default_factory=list)
    axe: dict = field(default_factory=dict)
    screenshot: Path | None = None
    heading: str = ""
    too_wide: dict[str, list[dict]] = field(default_factory=dict)
    players: dict[str, dict] = field(default_factory=dict)
    players_not_loaded: list[str] = field(default_factory=list)
    seconds: Counter = field(default_factory=Counter)


# The browser asks every site for /favicon.ico on its own; the book has none, and no page
# asks for it, so that 404 is no error of the page.
_FAVICON = re.compile(r"^http://127\.0\.0\.1:\d+/favicon\.ico - Failed to load resource")


def severe(driver) -> list[str]:
    """The console's SEVERE entries since the last call."""
    return [
        e["message"]
        for e in driver.get_log("browser")
        if e["level"] == "SEVERE" and not _FAVICON.match(e["message"])
    ]


def _exercise_toggles(driver, details_per_page: int = 2) -> list[dict]:
    """Open and close every solution toggle and a few ``<details>`` blocks; report each.

    The ``<details>`` blocks (hidden code cells) all work alike, so the first
    ``details_per_page`` of a page stand for the others and keep the visit short.
    """
    from selenium.webdriver.common.by import By

    results = []
    buttons = driver.find_elements(By.CSS_SELECTOR, "button.toggle-button")
    details = driver.find_elements(By.CSS_SELECTOR, "main details")[:details_per_page]
    for kind, handle in [("toggle", b) for b in buttons] + [("details", d) for d in details]:
        if kind == "toggle":
            block = driver.find_element(By.ID, handle.get_attribute("data-target"))
            clicker = handle
        else:
            block = handle
            clicker = handle.find_element(By.CSS_SELECTOR, "summary")
        label = " ".join((block.get_attribute("id") or clicker.text or "").split())[:60]
        driver.execute_script("arguments[0].scrollIntoView({block: 'center'})", clicker)
        before = driver.execute_script(_SHOWN, block)
        clicker.click()
        opened = driver.execute_script(_SHOWN, block)
        clicker.click()
        closed = not driver.execute_script(_SHOWN, block)
        results.append(
            {"kind": kind, "label": label, "hidden_at_first": not before, "opens": opened,
             "closes": closed}
        )
    return results


def screenshot_name(page: str) -> str:
    return page.removesuffix(".html").replace("/", "__") + ".png"


#: Every visit of the session, by built HTML folder and page.
_VISITS: dict[tuple[str, str], PageReport] = {}


def visit(driver, base_url: str, html_dir: Path, page: str,
          at_desktop: Callable[[Any], None] | None = None) -> PageReport:
    """Visit ``page`` (a path below ``html_dir``, served at ``base_url``) once per session.

    The page is loaded at the desktop width and typeset, probed, shot, its toggles opened and
    closed and axe run over it; ``at_desktop(driver)`` is called then, on the page as it stands
    (the book's printer prints it); then the window is narrowed to a phone's width (MathJax
    re-breaks the formulas, :func:`browser_utils.resize`), the page probed and shot again.
    The browser is left on a blank page at the desktop width. ``at_desktop`` is called only on
    the first visit of the page in the session.

    Returns
    -------
    PageReport
        The report of the first visit of ``page`` in this session.
    """
    key = (str(Path(html_dir).resolve()), page)
    if key not in _VISITS:
        _VISITS[key] = _visit(driver, base_url + page, page, at_desktop)
    return _VISITS[key]


def _visit(driver, url: str, page: str, at_desktop: Callable[[Any], None] | None) -> PageReport:
    report = PageReport(page)
    seconds = report.seconds
    severe(driver)
    started = time.perf_counter()
    state = open_page(driver, url)
    report.mathjax = state.get("mathjax")
    if "error" in state:
        report.console.append(f"MathJax typesetting failed: {state['error']}")
    wait_for_images(driver)
    report.players_not_loaded = driver.execute_async_script(_WAIT_PLAYERS)
    report.probe = driver.execute_script(_PROBE)
    report.title = report.probe["title"]
    report.heading = heading(driver)
    seconds["load and typeset"] += time.perf_counter() - started
    started = time.perf_counter()
    report.too_wide["desktop"] = driver.execute_script(_TOO_WIDE)
    driver.execute_script("window.scrollTo(0, 0)")
    report.screenshot = SCREENSHOTS / screenshot_name(page)
    report.screenshot.parent.mkdir(parents=True, exist_ok=True)
    driver.save_screenshot(str(report.screenshot))
    seconds["screenshots and phone width"] += time.perf_counter() - started
    started = time.perf_counter()
    report.toggles = _exercise_toggles(driver)
    seconds["toggles"] += time.perf_counter() - started
    started = time.perf_counter()
    driver.execute_script(axe_source())
    report.axe = driver.execute_async_script(_AXE_RUN)
    seconds["axe"] += time.perf_counter() - started
    if at_desktop is not None:
        started = time.perf_counter()
        at_desktop(driver)
        seconds["print"] += time.perf_counter() - started
    started = time.perf_counter()
    resize(driver, PHONE)
    report.too_wide["phone"] = driver.execute_script(_TOO_WIDE)
    report.players = driver.execute_script(_PLAYER_WIDTHS)
    driver.execute_script("window.scrollTo(0, 0)")
    phone = SCREENSHOTS / "phone" / screenshot_name(page)
    phone.parent.mkdir(parents=True, exist_ok=True)
    driver.save_screenshot(str(phone))
    report.console += severe(driver)
    driver.get("about:blank")
    driver.set_window_size(*DESKTOP)
    seconds["screenshots and phone width"] += time.perf_counter() - started
    return report
