"""The book's two editions: the student edition (the default of ``make book``) and the instructor's.

The instructor edition is the repository itself: every exercise page shows the
solutions folded behind a toggle. The student edition is built from a staging
tree that links to every source of the book except the exercise notebooks, which
are replaced by their student versions (``lib.grading.student.student_notebook``
with the ``{exercise}`` blocks kept for the book): solutions become
``raise NotImplementedError()``, outputs are cleared, demonstration cells that need
a solution are dropped, and the exercise pages are not executed (their outputs
could only come from solutions). The download button of an exercise page of that
edition therefore hands out the student notebook, and its launch buttons open the
committed student version in :data:`STUDENT_COPIES` (``_ext/editions.py``), which
``make student`` refreshes and the tests keep equal to what the instructor's
notebooks give.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import nbformat
import yaml

from .student import student_notebook

__all__ = ["EDITIONS", "EXERCISES", "STUDENT_COPIES", "stage_student_edition"]

EDITIONS = ("student", "instructor")
EXERCISES = Path("chapters") / "exercises"
"""Where the exercise notebooks live, relative to the book's root."""
STUDENT_COPIES = Path("editions") / "student"
"""Where the student versions are committed, for the launch buttons (relative to the root)."""

_SKIP = {".git", ".venv", "_build", "__pycache__", ".pytest_cache", ".hypothesis"}


def _link_tree(src: Path, dest: Path, replace: Path) -> None:
    """Mirror ``src`` into ``dest`` with symlinks, descending only along ``replace``."""
    dest.mkdir(parents=True, exist_ok=True)
    head = replace.parts[0] if replace.parts else None
    for entry in sorted(src.iterdir()):
        if entry.name in _SKIP or entry.name.startswith(".") or entry.name.endswith(".egg-info"):
            continue
        if entry.name == head and entry.is_dir():
            _link_tree(entry, dest / entry.name, Path(*replace.parts[1:]))
        else:
            (dest / entry.name).symlink_to(entry.resolve())


def _link_build_folder(root: Path, dest: Path, cache: str | None) -> None:
    """Give the edition the book's execution cache and vendored files, entry by entry.

    ``dest/_build`` holds a link to each entry of ``root/_build`` but the one the edition is
    staged in (``make book`` stages it in ``_build/editions``): a link to the whole folder would
    put the edition inside itself, a loop that every search of the source tree walks down.
    The execution cache (``cache``, ``execute.cache`` of the configuration) is made first if it
    belongs in ``_build``, so that the two editions share it.
    """
    build = root / "_build"
    if not build.is_dir():
        return
    if cache and (root / cache).resolve().parent == build.resolve():
        (root / cache).mkdir(exist_ok=True)
    (dest / "_build").mkdir()
    for entry in sorted(build.iterdir()):
        if not dest.is_relative_to(entry.resolve()):
            (dest / "_build" / entry.name).symlink_to(entry.resolve())


def stage_student_edition(root, dest) -> Path:
    """Write the source tree of the student edition into ``dest`` (emptied first).

    Parameters
    ----------
    root : str or Path
        The book's root (the folder holding ``_config.yml``).
    dest : str or Path
        The staging folder; build it with ``jupyter-book build dest``.

    Returns
    -------
    Path
        ``dest``.
    """
    root, dest = Path(root).resolve(), Path(dest).resolve()
    if not (root / "_config.yml").is_file():
        raise ValueError(f"root must be the book's folder (holding _config.yml), got {root}")
    if dest == root or root.is_relative_to(dest):
        raise ValueError(f"dest must be a folder of its own, not {dest}")
    if dest.exists():
        shutil.rmtree(dest)
    _link_tree(root, dest, EXERCISES)
    config = yaml.safe_load((root / "_config.yml").read_text(encoding="utf-8"))
    _link_build_folder(root, dest, (config.get("execute") or {}).get("cache"))
    for path in sorted((root / EXERCISES).glob("*.ipynb")):
        target = dest / EXERCISES / path.name
        target.unlink()
        nb = student_notebook(nbformat.read(path, as_version=4), plain_markdown=False)
        nb.metadata.setdefault("grading", {})["edition"] = "student"
        nbformat.write(nb, target)
    execute = config.setdefault("execute", {})
    execute["exclude_patterns"] = [*execute.get("exclude_patterns", []),
                                   f"{EXERCISES.as_posix()}/*"]
    config.setdefault("sphinx", {}).setdefault("config", {})["socrl_edition"] = "student"
    (dest / "_config.yml").unlink()
    (dest / "_config.yml").write_text(yaml.safe_dump(config, sort_keys=False, allow_unicode=True),
                                      encoding="utf-8")
    os.utime(dest)
    return dest
