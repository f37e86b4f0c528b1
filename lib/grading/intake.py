"""Taking in a submission: a regular file, never followed, read with a limit, parsed with limits.

The grader reads a submission exactly once, before any kernel starts, and never
through a link:

1. :func:`read_submission` calls ``lstat`` on the path, opens it with
   ``O_NOFOLLOW`` (a symbolic link is refused by the operating system, not by a
   check that could race) and ``O_NONBLOCK`` (a FIFO cannot hang the open),
   calls ``fstat`` on the open file and accepts a regular file only, the same
   inode that ``lstat`` saw. It reads at most ``max_bytes + 1`` bytes, so a
   file that is, or grows, larger is refused without being held in memory.
   Nothing is hashed or read from a file that is refused: a link to a
   classmate's notebook or to ``/etc/shadow`` is reported, and scored 0, by
   its own status.
2. :func:`parse_notebook` decodes UTF-8 and parses JSON with bounds: integers
   of at most :data:`MAX_INT_DIGITS` digits, nesting of at most
   :data:`MAX_JSON_DEPTH` levels, at most :data:`MAX_CELLS` cells (counted
   before ``nbformat`` validates anything, and before any kernel starts).
   An nbformat-3 notebook (cells inside ``worksheets``) is upgraded to
   version 4 by ``nbformat.reads``. Every code cell is parsed with
   ``ast.parse``, as the grader reads it for :mod:`lib.grading.provenance`:
   a cell nested too deeply for Python's parser (``RecursionError``,
   ``MemoryError``) refuses the notebook before any kernel starts, since where
   its answers come from cannot be checked. A notebook of more code than the
   caller will run (``max_code_chars``) is not parsed: it is refused unread.
3. After the batch, :func:`restore_submission` checks that the file is still
   the same regular file with the same bytes. A file changed in place is
   written back through a descriptor opened with ``O_NOFOLLOW`` on the same
   inode; a file replaced by a link or by another file is reported and never
   written through.

Each refusal raises :class:`Refused`, which carries a status of
:data:`STATUSES` (or ``not_a_notebook``) and a sentence saying why.
"""

from __future__ import annotations

import ast
import errno
import json
import os
import stat
import threading
import warnings
from dataclasses import dataclass
from pathlib import Path

__all__ = ["STATUSES", "MAX_BYTES", "MAX_CELLS", "MAX_JSON_DEPTH", "MAX_INT_DIGITS", "Refused",
           "Snapshot", "read_submission", "parse_notebook", "code_sources", "restore_submission"]

STATUSES = ("unreadable_code", "too_many_cells", "too_large", "unreadable_file",
            "not_a_regular_file")
"""The statuses of a refused file, in increasing severity (all score 0)."""

MAX_BYTES = 16 * 1024**2
"""Largest submission read, in bytes (``--max-notebook-mb``)."""

MAX_CELLS = 2000
"""Most cells a notebook may hold (the book's largest exercise has about 60)."""

MAX_JSON_DEPTH = 64
"""Deepest nesting of JSON arrays and objects (a notebook needs about 8)."""

MAX_INT_DIGITS = 100
"""Most digits of one integer in the notebook's JSON."""

_QUIET = threading.Lock()
"""``warnings.catch_warnings`` changes global state: one parse at a time."""
_READ = os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC
_WRITE = os.O_RDWR | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC


class Refused(Exception):
    """A submission the grader does not run: ``status`` and the sentence saying why."""

    def __init__(self, status: str, message: str):
        super().__init__(message)
        self.status = status


@dataclass(frozen=True)
class Snapshot:
    """The bytes of a submission and the file they were read from (device and inode)."""

    data: bytes
    device: int
    inode: int


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISLNK, "a symbolic link"), (stat.S_ISDIR, "a directory"),
                       (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISSOCK, "a socket"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device")):
        if test(mode):
            return name
    return "not a regular file"


def _not_regular(mode: int) -> Refused:
    return Refused("not_a_regular_file", f"the submission is {_kind(mode)}, not a regular file; "
                   "it was not read")


def _too_large(max_bytes: int) -> Refused:
    return Refused("too_large", f"the file is larger than {max_bytes:,} bytes (the limit set by "
                   "--max-notebook-mb), so it was not graded")


def _read_at_most(fd: int, limit: int) -> bytes:
    chunks, size = [], 0
    while size <= limit:
        chunk = os.read(fd, min(1 << 20, limit + 1 - size))
        if not chunk:
            break
        chunks.append(chunk)
        size += len(chunk)
    return b"".join(chunks)


def _open(path: Path, flags: int, expected: tuple[int, int] | None = None) -> tuple[int, os.stat_result]:
    """Open ``path`` without following it; a regular file only (and the expected inode)."""
    try:
        before = os.lstat(path)
    except OSError as exc:
        raise Refused("unreadable_file", f"the file cannot be read ({exc.strerror})") from None
    if not stat.S_ISREG(before.st_mode):
        raise _not_regular(before.st_mode)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise _not_regular(stat.S_IFLNK) from None
        raise Refused("unreadable_file", f"the file cannot be opened ({exc.strerror})") from None
    info = os.fstat(fd)
    same = (info.st_dev, info.st_ino) == (before.st_dev, before.st_ino)
    if not stat.S_ISREG(info.st_mode) or not same or (
            expected is not None and (info.st_dev, info.st_ino) != expected):
        os.close(fd)
        if not stat.S_ISREG(info.st_mode):
            raise _not_regular(info.st_mode)
        raise Refused("not_a_regular_file", "the file was replaced while it was being opened")
    return fd, info


def read_submission(path, max_bytes: int = MAX_BYTES) -> Snapshot:
    """Read a submission's bytes: a regular file, not followed, at most ``max_bytes``.

    Parameters
    ----------
    path : str or Path
    max_bytes : int
        Larger files are refused with status ``too_large``.

    Returns
    -------
    Snapshot

    Raises
    ------
    Refused
        ``not_a_regular_file`` (a symbolic link, directory, FIFO, socket or
        device), ``too_large`` or ``unreadable_file``.
    """
    if not isinstance(max_bytes, int) or isinstance(max_bytes, bool) or max_bytes < 1:
        raise ValueError(f"max_bytes must be a whole number >= 1, got {max_bytes!r}")
    fd, info = _open(Path(path), _READ)
    try:
        if info.st_size > max_bytes:
            raise _too_large(max_bytes)
        data = _read_at_most(fd, max_bytes)
    except OSError as exc:
        raise Refused("unreadable_file", f"the file cannot be read ({exc.strerror})") from None
    finally:
        os.close(fd)
    if len(data) > max_bytes:
        raise _too_large(max_bytes)
    return Snapshot(data, info.st_dev, info.st_ino)


def restore_submission(path, snapshot: Snapshot) -> str | None:
    """Check a submission after the batch; write its bytes back if it changed in place.

    Returns
    -------
    str or None
        ``None`` when the file is unchanged, else the sentence to report: the
        file was restored byte for byte, or it was replaced (by a link, a
        directory, another file) and was left alone, never written through.
    """
    path = Path(path)
    inode = (snapshot.device, snapshot.inode)
    try:
        fd, _ = _open(path, _READ, inode)
    except Refused:
        return _REPLACED
    try:
        unchanged = _read_at_most(fd, len(snapshot.data)) == snapshot.data and not os.read(fd, 1)
    except OSError as exc:
        return f"the file could not be checked after the batch ({exc.strerror})"
    finally:
        os.close(fd)
    if unchanged:
        return None
    try:
        fd, _ = _open(path, _WRITE, inode)
    except Refused as exc:
        return _REPLACED if exc.status == "not_a_regular_file" else \
            f"the file was changed while the batch ran and could not be restored ({exc})"
    try:
        os.ftruncate(fd, 0)
        view = memoryview(snapshot.data)
        offset = 0
        while offset < len(view):
            offset += os.pwrite(fd, view[offset:], offset)
    except OSError as exc:
        return f"the file was changed while the batch ran and could not be restored ({exc.strerror})"
    finally:
        os.close(fd)
    return ("the file was changed while the batch ran (by some kernel of the batch) and has been "
            "restored byte for byte")


_REPLACED = ("the file was replaced while the batch ran (by some kernel of the batch); it was not "
             "restored, since writing to what replaced it could write through a link")


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        raise ValueError(f"an integer of more than {MAX_INT_DIGITS} digits")
    return int(text)


def _depth(value) -> int:
    """The nesting depth of parsed JSON, without recursion; stops past :data:`MAX_JSON_DEPTH`."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, dict | list):
            deepest = max(deepest, depth)
            if deepest > MAX_JSON_DEPTH:
                return deepest
            stack.extend((v, depth + 1) for v in (node.values() if isinstance(node, dict) else node))
    return deepest


def _cell_count(raw: dict) -> int:
    if isinstance(raw.get("cells"), list):
        return len(raw["cells"])
    sheets = raw.get("worksheets")
    if raw.get("nbformat") == 3 and isinstance(sheets, list) and all(
            isinstance(w, dict) and isinstance(w.get("cells"), list) for w in sheets):
        return sum(len(w["cells"]) for w in sheets)
    raise Refused("not_a_notebook", "the file is JSON but not a Jupyter notebook (no cell list)")


def parse_notebook(data: bytes, max_cells: int = MAX_CELLS, max_code_chars: int | None = None):
    """Parse a submission's bytes as a notebook (nbformat 4; version 3 is upgraded).

    Parameters
    ----------
    data : bytes
    max_cells : int
        Most cells accepted.
    max_code_chars : int, optional
        When the code cells (:func:`code_sources`) hold more characters than this,
        they are not parsed with ``ast.parse``: the caller refuses such a notebook
        unrun, and parsing megabytes of code would only cost the grader's time.

    Returns
    -------
    nbformat.NotebookNode

    Raises
    ------
    Refused
        ``not_a_notebook`` (not UTF-8, not JSON, too deeply nested, an
        oversized integer, not a notebook) or ``too_many_cells``.
    """
    import nbformat

    try:
        text = data.decode("utf-8")
        raw = json.loads(text, parse_int=_bounded_int)
    except RecursionError:
        raise Refused("not_a_notebook", "the file's JSON is nested too deeply to be a "
                      "notebook") from None
    except ValueError as exc:
        why = str(exc) if "digits" in str(exc) else "not valid JSON"
        raise Refused("not_a_notebook", f"the file is not a notebook ({why})") from None
    if _depth(raw) > MAX_JSON_DEPTH:
        raise Refused("not_a_notebook", f"the file's JSON is nested deeper than {MAX_JSON_DEPTH} "
                      "levels, which no notebook needs")
    if not isinstance(raw, dict):
        raise Refused("not_a_notebook", "the file is JSON but not a Jupyter notebook (no cell list)")
    cells = _cell_count(raw)
    if cells > max_cells:
        raise Refused("too_many_cells", f"the notebook has {cells:,} cells, more than the "
                      f"{max_cells:,} the grader accepts")
    try:
        with _QUIET, warnings.catch_warnings():
            warnings.simplefilter("ignore")  # nbformat's warnings quote the notebook's cell ids
            nb = nbformat.reads(text, as_version=4, capture_validation_error={})
    except Exception as exc:  # noqa: BLE001 - any malformed notebook
        raise Refused("not_a_notebook", "the file is not a readable notebook "
                      f"({type(exc).__name__})") from None
    if max_code_chars is None or sum(map(len, code_sources(nb))) <= max_code_chars:
        _check_code_is_readable(nb)
    return nb


def code_sources(nb) -> list[str]:
    """The source of every code cell that holds more than white space, in order.

    Parameters
    ----------
    nb : dict
        A parsed notebook (version 4).

    Returns
    -------
    list of str
    """
    sources = []
    for cell in nb.get("cells", []):
        if isinstance(cell, dict) and cell.get("cell_type") == "code":
            src = cell.get("source", "")
            if isinstance(src, list):
                src = "".join(s for s in src if isinstance(s, str))
            if isinstance(src, str) and src.strip():
                sources.append(src)
    return sources


def _check_code_is_readable(nb) -> None:
    """Parse each non-empty code cell (numbered as the grader numbers them); refuse the unparseable."""
    number = 0
    for cell in nb.get("cells", []):
        source = cell.get("source", "") if isinstance(cell, dict) else ""
        if cell.get("cell_type") != "code" or not isinstance(source, str) or not source.strip():
            continue
        number += 1
        try:
            ast.parse(source)
        except (SyntaxError, ValueError):
            continue  # the kernel reports it as the cell's error
        except (RecursionError, MemoryError):
            raise Refused("unreadable_code", f"code cell {number} is nested too deeply for the "
                          "grader to read its source, so where its answers come from cannot be "
                          "checked; the notebook is not graded") from None
