"""Fixes to the book's HTML that its configuration cannot express.

* Sphinx 7.4 writes an inline script twice when an extension registers it after the builder
  has started, as sphinx-thebe does with its settings; the second copy fails in every
  reader's browser with "Identifier 'THEBE_JS_URL' has already been declared". Each page
  keeps the first copy of every script.
* The theme's colour mode defaults to an empty string, which its own script rejects with a
  console error ("Got invalid theme mode"); it defaults to "auto" (the reader's system
  setting), which is what the script falls back to. And the theme's top bar, which on a
  wide screen holds nothing but a second search field above the sidebar's, is left out.

And accessibility fixes to the theme's, myst-nb's and docutils' markup, the first three for
WCAG 2.5.3 ("label in name": a control's accessible name must contain its visible text, which
axe-core rates serious):

* the search field button reads "Search Ctrl+K" but is named "Search": it is named by its
  text;
* the colour-mode button, named "Color mode", holds icons titled "Light", "Dark" and "System
  Settings": the icons lose their titles (the button's tooltip stays);
* a hidden code cell's toggle reads "Show code cell source" but is named "Toggle hidden
  content": it is named by its text;
* docutils marks each reference of a bibliography list with the deprecated ARIA role
  ``doc-biblioentry``, which a ``role="list"`` may not hold: they become list items;
* the book's title at the top of the sidebar, a link to the first page, lies outside every
  landmark, so a screen reader's landmark list skips it: it becomes a navigation landmark
  named "Book".

``static/book_html.css`` darkens links inside the tinted theorem and exercise boxes to a
contrast of 4.5:1 (WCAG 2 AA), and wraps long code lines in print so that none is cut off
at the edge of the PDF's page.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

_LABEL_IN_NAME = [
    (re.compile(r'(<button class="btn search-button-field[^"]*"[^>]*?) aria-label="Search"'), r"\1"),
    (re.compile(r'(<i class="theme-switch [^"]*"[^>]*?)\s+title="[^"]*"'), r"\1"),
    (re.compile(r'<summary aria-label="Toggle hidden content">'), "<summary>"),
    (re.compile(r'(<div class="citation"[^>]*?) role="doc-biblioentry"'), r'\1 role="listitem"'),
    (re.compile(r'<div class="sidebar-primary-item">(\s*<a class="navbar-brand logo".*?</a>)</div>', re.S),
     r'<nav class="sidebar-primary-item" aria-label="Book">\1</nav>'),
]


def _script_key(script: Any) -> tuple[str, tuple[tuple[str, str], ...]]:
    """The file (``None`` and ``""`` alike: an inline script) and the attributes."""
    filename = getattr(script, "filename", script) or ""
    attributes = getattr(script, "attributes", {}) or {}
    return str(filename), tuple(sorted((k, str(v)) for k, v in attributes.items()))


def drop_duplicate_scripts(app, pagename, templatename, context, doctree) -> None:
    """Keep the first of several identical ``<script>`` entries of a page."""
    if "script_files" not in context:
        return
    seen: set[tuple[str, tuple[tuple[str, str], ...]]] = set()
    unique = []
    for script in context["script_files"]:
        key = _script_key(script)
        if key not in seen:
            seen.add(key)
            unique.append(script)
    context["script_files"] = unique


def theme_defaults(app, config) -> None:
    """A valid colour mode (``html_context``) and no top bar, unless the config says else."""
    context = dict(config.html_context or {})
    if not context.get("default_mode"):
        context["default_mode"] = "auto"
    config.html_context = context
    config.html_theme_options.setdefault("navbar_persistent", [])


def label_in_name(html: str) -> str:
    """Apply the accessible-name fixes listed in the module docstring to a page."""
    for pattern, replacement in _LABEL_IN_NAME:
        html = pattern.sub(replacement, html)
    return html


def fix_rendered_pages(app) -> None:
    """Pass every page the HTML builder renders through :func:`label_in_name`."""
    templates = getattr(app.builder, "templates", None)
    if app.builder.format != "html" or templates is None:
        return
    render = templates.render

    def render_fixed(template: str, context: dict) -> str:
        return label_in_name(render(template, context))

    templates.render = render_fixed


def add_stylesheet(app, config) -> None:
    """Serve ``static/book_html.css`` with the book and load it on every page."""
    static = str(Path(__file__).parent / "static")
    if static not in config.html_static_path:
        config.html_static_path = [*config.html_static_path, static]
    app.add_css_file("book_html.css")


def setup(app) -> dict[str, bool]:
    app.connect("config-inited", theme_defaults)
    app.connect("config-inited", add_stylesheet)
    app.connect("builder-inited", fix_rendered_pages)
    app.connect("html-page-context", drop_duplicate_scripts)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
