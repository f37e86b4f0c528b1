"""MathJax 4 served from the book itself, with automatic line breaking of wide displays.

``make book`` installs the pinned ``mathjax`` package and its default font
(``@mathjax/mathjax-newcm-font``) from the npm registry into
``_build/vendor/mathjax-<version>/node_modules``; the version is ``MATHJAX_VERSION`` in the
Makefile, its one place. After an HTML build this extension copies what a browser loads into
``_static/mathjax``: the combined component ``tex-chtml.js`` (TeX input, CommonHTML output,
the font's main data), the components it loads on demand (``input/``, ``output/``, ``a11y/``,
``ui/``, ``sre/``) and the font's CommonHTML files under ``_static/mathjax/fonts``.

The MathJax configuration (``mathjax3_config``, which Sphinx writes as ``window.MathJax``)
points the font loader there instead of at a CDN, and asks the CommonHTML output to break a
display equation wider than its column into lines (``displayOverflow: "linebreak"``), so one
source line reads as one line on a desktop and as several on a phone. MathJax measures the
column once; ``static/formula_reflow.js`` measures again and re-breaks when the window's width
changes. (The theme lays out ``div.math`` as a flex row, which would squeeze MathJax's
measuring element beside the TeX source; ``static/book_html.css`` gives it the whole row.)
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

from sphinx.errors import ExtensionError

#: What the pages load, relative to the ``mathjax`` package.
MATHJAX_FILES = ("tex-chtml.js", "input", "output", "a11y", "ui", "sre")
#: What the CommonHTML output loads of the font package, relative to it.
FONT_FILES = ("chtml.js", "chtml")
FONT_PACKAGE = "@mathjax/mathjax-newcm-font"

#: ``window.MathJax``: fonts from the book, wide displays broken into lines, and for screen
#: readers the formula's MathML beside it (as MathJax 3 did) rather than speech strings that
#: MathJax 4 would compute for every formula on loading (five to ten times the typesetting time;
#: a reader can switch speech on in MathJax's menu).
MATHJAX_CONFIG = {
    "loader": {"paths": {"fonts": "[mathjax]/fonts"}},
    "output": {"displayOverflow": "linebreak", "linebreaks": {"inline": True, "width": "100%"}},
    "options": {
        "menuOptions": {
            "settings": {"enrich": False, "speech": False, "braille": False, "assistiveMml": True},
        },
    },
}


def mathjax_version(book_root: Path) -> str:
    """Return ``MATHJAX_VERSION`` of the book's Makefile."""
    makefile = book_root / "Makefile"
    match = re.search(r"^MATHJAX_VERSION\s*:?=\s*(\S+)\s*$", makefile.read_text(encoding="utf8"), re.M)
    if match is None:
        raise ExtensionError(f"{makefile}: no MATHJAX_VERSION line (the pinned MathJax version)")
    return match.group(1)


def vendored_packages(book_root: Path) -> Path:
    """Return the ``node_modules`` folder holding the pinned MathJax and its font.

    Raises
    ------
    sphinx.errors.ExtensionError
        If either package is missing or has another version than the Makefile pins.
    """
    version = mathjax_version(book_root)
    modules = book_root / "_build" / "vendor" / f"mathjax-{version}" / "node_modules"
    for package in ("mathjax", FONT_PACKAGE):
        manifest = modules / package / "package.json"
        found = json.loads(manifest.read_text(encoding="utf8")).get("version") if manifest.is_file() else None
        if found != version:
            raise ExtensionError(
                f"MathJax {version} is not installed at {modules} ({package}: {found or 'missing'}). "
                "Run `make book`, which installs it with npm."
            )
    return modules


def _copy(source: Path, target: Path) -> None:
    if source.is_dir():
        shutil.copytree(source, target, dirs_exist_ok=True)
    else:
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(source, target)


def configure(app, config) -> None:
    """Check that MathJax is installed and merge :data:`MATHJAX_CONFIG` into the config."""
    vendored_packages(Path(app.srcdir))
    merged = dict(config.mathjax3_config or {})
    for key, value in MATHJAX_CONFIG.items():
        merged[key] = {**value, **merged.get(key, {})}
    config.mathjax3_config = merged


def copy_mathjax(app, exception) -> None:
    """After a successful HTML build, copy MathJax and its font into ``_static/mathjax``."""
    if exception is not None or app.builder.format != "html":
        return
    modules = vendored_packages(Path(app.srcdir))
    target = Path(app.outdir) / "_static" / "mathjax"
    for name in MATHJAX_FILES:
        _copy(modules / "mathjax" / name, target / name)
    for name in FONT_FILES:
        _copy(modules / FONT_PACKAGE / name, target / "fonts" / "mathjax-newcm-font" / name)


def add_reflow_script(app, config) -> None:
    """Serve ``static/formula_reflow.js`` with the book and load it on every page."""
    static = str(Path(__file__).parent / "static")
    if static not in config.html_static_path:
        config.html_static_path = [*config.html_static_path, static]
    app.add_js_file("formula_reflow.js")


def setup(app) -> dict[str, bool]:
    app.connect("config-inited", configure)
    app.connect("config-inited", add_reflow_script)
    app.connect("build-finished", copy_mathjax)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
