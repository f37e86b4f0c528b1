"""Cross-references to ``lib`` by the names a reader imports: ``lib.expected_return`` as well as
``lib.mdp.expected_return``.

The API pages (``api/``) document every public name once, under the module that defines it
(``lib.mdp.expected_return``). The chapters call the same function as ``lib.expected_return``,
the package's re-export. A Python-domain reference whose target is such a re-export, or a
member of one (``lib.SoftmaxPolicy.log_prob``), is resolved to the defining module's entry, so
either spelling links to the one entry; a target that is neither stays unresolved and fails the
nitpicky build as before.

The signatures name a few numpy types (``numpy.ndarray``, ``numpy.random.Generator``); the book
is built offline, without numpy's inventory to link them to, so exactly these are exempt from
the nitpicky check.
"""

from __future__ import annotations

import importlib
import inspect
from typing import Any

PACKAGE = "lib"
EXTERNAL_TYPES = {("py:class", name) for name in (
    "numpy.ndarray", "numpy.random.Generator", "numpy.random._generator.Generator", "numpy.dtype",
    "pathlib.Path",
)}


def canonical_target(target: str, package: str = PACKAGE) -> str | None:
    """The documented name of ``target`` if it reaches a re-export of ``package``, else ``None``.

    ``lib.expected_return`` becomes ``lib.mdp.expected_return``;
    ``lib.SoftmaxPolicy.log_prob`` becomes ``lib.policies.SoftmaxPolicy.log_prob``; a target
    already under its defining module, or not under ``package`` at all, gives ``None``.
    """
    head, _, rest = target.partition(".")
    if head != package or not rest:
        return None
    name, _, member = rest.partition(".")
    module = importlib.import_module(package)
    if name not in getattr(module, "__all__", ()):
        return None
    obj = getattr(module, name)
    if inspect.ismodule(obj):
        return None
    home = getattr(obj, "__module__", None)
    qualname = getattr(obj, "__qualname__", name)
    if not home or home == package:
        return None
    return ".".join(part for part in (home, qualname, member) if part)


def resolve_reexport(app, env, node, contnode) -> Any:
    """``missing-reference`` handler: retry a ``py`` reference under its defining module's name."""
    if node.get("refdomain") != "py":
        return None
    target = canonical_target(node.get("reftarget", ""))
    if target is None:
        return None
    domain = env.get_domain("py")
    return domain.resolve_xref(env, node["refdoc"], app.builder, node["reftype"], target, node, contnode)


def exempt_external_types(app, config) -> None:
    """Add :data:`EXTERNAL_TYPES` to ``nitpick_ignore``."""
    config.nitpick_ignore = [*config.nitpick_ignore, *sorted(EXTERNAL_TYPES)]


def setup(app) -> dict[str, bool]:
    app.connect("config-inited", exempt_external_types)
    app.connect("missing-reference", resolve_reexport)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
