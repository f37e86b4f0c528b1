"""The API reference (``api/``): a page per public module of ``lib``, every public name documented,
and references by the short names ``lib.X`` resolving to the entry under the defining module.

The first tests read the sources only; the last ones read the strict build of ``conftest.py``.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import re
import sys

import pytest
import yaml
from browser_utils import BOOK_ROOT, toc_docnames

import lib

sys.path.insert(0, str(BOOK_ROOT / "_ext"))
from lib_api import canonical_target  # noqa: E402

# Every module has a page; lib.grading's holds the grader's modules too (api/grading.md).
UNDOCUMENTED_PACKAGES: set[str] = set()


def _public_modules() -> list[str]:
    return sorted(
        m.name for m in pkgutil.iter_modules(lib.__path__)
        if not m.name.startswith("_") and m.name not in UNDOCUMENTED_PACKAGES
    )


def _public_members(cls) -> dict[str, object]:
    """The public methods and properties a class defines itself or inherits from ``lib``."""
    members = {}
    for base in reversed(cls.__mro__):
        if base.__module__.startswith("lib"):
            members.update({k: v for k, v in vars(base).items() if not k.startswith("_")})
    return members


def _own_doc(obj) -> str | None:
    obj = obj.fget if isinstance(obj, property) else getattr(obj, "__func__", obj)
    return getattr(obj, "__doc__", None)


def test_every_public_module_has_an_api_page_in_the_table_of_contents():
    docnames = toc_docnames(BOOK_ROOT)
    for name in _public_modules():
        page = BOOK_ROOT / "api" / f"{name}.md"
        assert page.is_file(), f"lib.{name} has no API page {page}"
        assert re.search(rf"^\.\. automodule:: lib\.{name}$", page.read_text(), re.M), page
        assert f"api/{name}" in docnames, f"api/{name} is not in _toc.yml"
    api = [d for d in docnames if d.startswith("api/")]
    assert api[0] == "api/index" and docnames.index("api/index") > docnames.index("chapters/appendix_performance")


@pytest.mark.parametrize("module", _public_modules())
def test_every_public_name_and_member_has_its_own_docstring(module):
    mod = importlib.import_module(f"lib.{module}")
    assert mod.__doc__, f"lib.{module} has no module docstring"
    missing = []
    for name in mod.__all__:
        obj = getattr(mod, name)
        if inspect.isclass(obj):
            missing += [f"{name}.{k}" for k, v in _public_members(obj).items()
                        if (callable(v) or isinstance(v, property | classmethod)) and not _own_doc(v)]
        if (inspect.isclass(obj) or inspect.isfunction(obj)) and not obj.__doc__:
            missing.append(name)
    assert not missing, f"lib.{module}: public names without a docstring: {missing}"


def test_no_docstring_holds_a_control_character():
    """A ``\\t`` or ``\\b`` in a docstring that is not raw (``:math:`\\theta```) becomes a tab or a backspace."""
    bad = []
    for path in sorted((BOOK_ROOT / "lib").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf8"))):
            if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
                doc = ast.get_docstring(node, clean=False) or ""
                if any(c in doc for c in "\t\b\v\f\r\a"):
                    bad.append(f"{path.relative_to(BOOK_ROOT)}: {getattr(node, 'name', 'module')}")
    assert not bad, f"docstrings with a control character (make them raw, r\"\"\"...\"\"\"): {bad}"


def test_the_package_page_lists_every_name_lib_exports():
    text = (BOOK_ROOT / "api" / "index.md").read_text()
    listed = set(re.findall(r"^   (\w+)$", text, re.M))
    exported = {n for n in lib.__all__ if not inspect.ismodule(getattr(lib, n))}
    assert listed == exported


@pytest.mark.parametrize(
    ("target", "expected"),
    [
        ("lib.expected_return", "lib.mdp.expected_return"),
        ("lib.FiniteMDP", "lib.mdp.FiniteMDP"),
        ("lib.SoftmaxPolicy.log_prob", "lib.policies.SoftmaxPolicy.log_prob"),
        ("lib.reinforce", "lib.training.reinforce"),
        ("lib.mdp.expected_return", None),
        ("lib.mdp", None),
        ("lib.no_such_name", None),
        ("numpy.ndarray", None),
        ("lib", None),
    ],
)
def test_short_names_are_resolved_to_their_defining_module(target, expected):
    assert canonical_target(target) == expected


def test_the_book_builds_the_api_pages_with_the_config_it_names():
    config = yaml.safe_load((BOOK_ROOT / "_config.yml").read_text())
    extensions = config["sphinx"]["extra_extensions"]
    assert {"sphinx.ext.autodoc", "sphinx.ext.napoleon"} <= set(extensions)
    assert "lib_api" in config["sphinx"]["local_extensions"]


def test_every_documented_name_has_an_entry_on_its_module_page(built_book):
    for module in _public_modules():
        html = (built_book.html / "api" / f"{module}.html").read_text(encoding="utf8")
        mod = importlib.import_module(f"lib.{module}")
        missing = [n for n in mod.__all__ if f'id="lib.{module}.{n}"' not in html]
        assert not missing, f"api/{module}.html has no entry for {missing}"


@pytest.mark.parametrize(
    ("role_target", "href"),
    [
        ("lib.expected_return", "mdp.html#lib.mdp.expected_return"),
        ("lib.mdp.expected_return", "mdp.html#lib.mdp.expected_return"),
        ("lib.SoftmaxPolicy.log_prob", "policies.html#lib.policies.SoftmaxPolicy.log_prob"),
        ("lib.policies.SoftmaxPolicy.log_prob", "policies.html#lib.policies.SoftmaxPolicy.log_prob"),
    ],
)
def test_short_and_full_references_link_to_the_same_entry(built_book, role_target, href):
    """``api/index.md`` uses both spellings in ``{py:func}`` and ``{py:meth}`` roles."""
    html = (built_book.html / "api" / "index.html").read_text(encoding="utf8")
    links = re.findall(rf'<a class="reference internal" href="([^"]+)"[^>]*><code[^>]*><span class="pre">'
                       rf'{re.escape(role_target)}(?:\(\))?</span>', html)
    assert href in links, f"{role_target}: links {links}"
