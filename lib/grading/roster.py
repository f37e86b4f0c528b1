"""Grades keyed by student, and a gradebook file Canvas imports.

A roster is a CSV file with one row per student (or per student and file
pattern). Its columns, by header name (case and spaces do not matter):

``file``
    A submission's path, or a glob pattern matched against the end of the
    path (``alice_*.ipynb``, ``alice/*.ipynb``). Required.
``student_id``
    The student's identifier in the institution's records: Canvas's
    "SIS User ID". Required.
``name``
    The student's name, as the LMS shows it. Required.
``email``, ``section``, ``canvas_id``, ``sis_login_id``
    Optional. ``canvas_id`` is Canvas's own numeric user ID (the "ID" column
    of a Canvas gradebook export); ``sis_login_id`` defaults to ``email``.

A student may have several rows (one per pattern) if the name agrees. Every
submission must match at most one student: a file that matches the patterns of
two students is an error, and so are two files of one student for the same
exercise. Submissions that match nobody and students without a submission are
reported, not errors.

The Canvas file follows the layout of Canvas's gradebook import (its
``GradebookImporter``): a header row ``Student, ID, SIS User ID, SIS Login ID,
Section`` then one column per assignment; a second row whose first cell is
``Points Possible`` and which gives each assignment's points; then one row per
student. Canvas finds the student by ``ID``, else by ``SIS User ID``, else by
``SIS Login ID``, else by name. An assignment column whose title is
``Name (12345)`` updates the existing assignment 12345; any other title creates
a new assignment. An empty cell leaves the grade alone.
"""

from __future__ import annotations

import csv
import fnmatch
import io
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path, PurePath

__all__ = ["RosterError", "Student", "Roster", "RosterMatch", "read_roster", "match_roster",
           "canvas_csv", "write_roster_reports", "CANVAS_STUDENT_COLUMNS"]

CANVAS_STUDENT_COLUMNS = ("Student", "ID", "SIS User ID", "SIS Login ID", "Section")

_ALIASES = {
    "file": "file", "files": "file", "pattern": "file", "file_pattern": "file",
    "submission": "file",
    "student_id": "student_id", "id": "student_id", "sis_user_id": "student_id",
    "name": "name", "student": "name", "student_name": "name",
    "email": "email", "e_mail": "email",
    "section": "section",
    "canvas_id": "canvas_id", "canvas_user_id": "canvas_id",
    "sis_login_id": "sis_login_id", "login": "sis_login_id", "login_id": "sis_login_id",
}
_REQUIRED = ("file", "student_id", "name")


class RosterError(ValueError):
    """A roster that cannot be read, or submissions that cannot be assigned to students."""


@dataclass
class Student:
    """One student of the roster, with the file patterns that are theirs."""

    student_id: str
    name: str
    email: str = ""
    section: str = ""
    canvas_id: str = ""
    sis_login_id: str = ""
    patterns: list[str] = field(default_factory=list)
    rows: list[int] = field(default_factory=list)


@dataclass
class Roster:
    """The students of a roster, in the roster's order."""

    path: str
    students: list[Student]

    def __len__(self) -> int:
        return len(self.students)


def _key(header: str) -> str:
    return "_".join(header.strip().lower().replace("-", " ").split())


def _columns(header: list[str], where: str) -> dict[str, int]:
    columns: dict[str, int] = {}
    for i, raw in enumerate(header):
        key = _key(raw)
        if not key:
            continue
        if key not in _ALIASES:
            known = ", ".join(sorted({"file", "student_id", "name", "email", "section",
                                      "canvas_id", "sis_login_id"}))
            raise RosterError(f"{where}, column {i + 1}: unknown column {raw!r} (known: {known})")
        name = _ALIASES[key]
        if name in columns:
            raise RosterError(f"{where}, column {i + 1}: {raw!r} repeats the column {name!r}")
        columns[name] = i
    missing = [c for c in _REQUIRED if c not in columns]
    if missing:
        raise RosterError(f"{where}: the header lacks the column(s) {', '.join(missing)} "
                          f"(found {', '.join(map(repr, header)) or 'nothing'})")
    return columns


def _parse(text: str, where: str) -> list[Student]:
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise RosterError(f"{where} is empty: expected a header row (file, student_id, name)")
    columns = _columns(rows[0], where)
    by_id: dict[str, Student] = {}
    for number, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        cells = {}
        for name, i in columns.items():
            value = row[i].strip() if i < len(row) else ""
            if name in _REQUIRED and not value:
                raise RosterError(f"{where}, row {number}, column {rows[0][i]!r}: empty "
                                  f"(every row needs a {name})")
            cells[name] = value
        if len(row) > len(rows[0]) and any(c.strip() for c in row[len(rows[0]):]):
            raise RosterError(f"{where}, row {number}: more cells than the header has columns")
        sid = cells["student_id"]
        student = by_id.get(sid)
        if student is None:
            student = by_id[sid] = Student(sid, cells["name"])
        elif student.name != cells["name"]:
            raise RosterError(f"{where}, row {number}, column {rows[0][columns['name']]!r}: "
                              f"student {sid} is called {student.name!r} in row "
                              f"{student.rows[0]} and {cells['name']!r} here")
        for attr in ("email", "section", "canvas_id", "sis_login_id"):
            value = cells.get(attr, "")
            old = getattr(student, attr)
            if value and old and value != old:
                raise RosterError(f"{where}, row {number}, column "
                                  f"{rows[0][columns[attr]]!r}: student {sid} has "
                                  f"{old!r} in row {student.rows[0]} and {value!r} here")
            if value:
                setattr(student, attr, value)
        student.patterns.append(cells["file"])
        student.rows.append(number)
    if not by_id:
        raise RosterError(f"{where} has a header but no students")
    for student in by_id.values():
        student.sis_login_id = student.sis_login_id or student.email
    return list(by_id.values())


def read_roster(path) -> Roster:
    """Read a roster CSV file (UTF-8, with or without a byte-order mark).

    Raises
    ------
    RosterError
        Naming the file, the row and the column of the first problem.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise RosterError(f"roster {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise RosterError(f"roster {path} cannot be read as UTF-8 text: {exc}") from None
    try:
        return Roster(str(path), _parse(text, f"roster {path}"))
    except csv.Error as exc:
        raise RosterError(f"roster {path} is not valid CSV: {exc}") from None


def _matches(file: str, pattern: str) -> bool:
    if file == pattern or os.path.normpath(file) == os.path.normpath(pattern):
        return True
    if not any(ch in pattern for ch in "*?["):
        return PurePath(file).match(pattern) if "/" in pattern else PurePath(file).name == pattern
    return PurePath(file).match(pattern) or fnmatch.fnmatchcase(file, pattern)


@dataclass
class RosterMatch:
    """Which submission belongs to whom.

    Attributes
    ----------
    by_student : dict
        Student id -> {exercise name -> result}.
    unmatched : list
        Results whose file matches no student's pattern.
    missing : list of Student
        Students with no submission at all.
    unplaced : list of (Student, result)
        Submissions of a known student whose exercise could not be told (not a
        notebook, no grading metadata): they score in no column.
    """

    roster: Roster
    by_student: dict[str, dict[str, object]]
    unmatched: list
    missing: list[Student]
    unplaced: list


def match_roster(results: Iterable, roster: Roster) -> RosterMatch:
    """Assign each graded submission to the one student whose pattern matches its file.

    Parameters
    ----------
    results : iterable of SubmissionResult
        Anything with ``file`` and ``exercise`` attributes.
    roster : Roster

    Raises
    ------
    RosterError
        When a file matches two students, or one student has two files for the
        same exercise.
    """
    by_student: dict[str, dict[str, object]] = {s.student_id: {} for s in roster.students}
    unmatched, unplaced = [], []
    seen: set[str] = set()
    for result in results:
        owners = [s for s in roster.students if any(_matches(result.file, p) for p in s.patterns)]
        if not owners:
            unmatched.append(result)
            continue
        if len(owners) > 1:
            who = "; ".join(f"{s.student_id} ({s.name}, row {s.rows[0]})" for s in owners)
            raise RosterError(f"submission {result.file} matches more than one student: {who}")
        student = owners[0]
        seen.add(student.student_id)
        if not result.exercise:
            unplaced.append((student, result))
            continue
        mine = by_student[student.student_id]
        if result.exercise in mine:
            raise RosterError(f"student {student.student_id} ({student.name}) has two submissions "
                              f"for exercise {result.exercise}: {mine[result.exercise].file} and "
                              f"{result.file}")
        mine[result.exercise] = result
    missing = [s for s in roster.students if s.student_id not in seen]
    return RosterMatch(roster, by_student, unmatched, missing, unplaced)


def _points(exercises: Mapping[str, object]) -> dict[str, float]:
    out = {}
    for name, value in exercises.items():
        points = getattr(value, "points", value)
        if not isinstance(points, int | float) or isinstance(points, bool) or points < 0:
            raise ValueError(f"exercises[{name!r}] must be an Exercise or a number of points >= 0")
        out[name] = float(points)
    return out


def _fmt(x: float) -> str:
    return f"{x:.4f}".rstrip("0").rstrip(".")


def canvas_csv(match: RosterMatch, exercises: Mapping[str, object], *,
               titles: Mapping[str, str] | None = None, missing: str = "") -> str:
    """The text of a CSV file that Canvas's gradebook import accepts.

    Parameters
    ----------
    match : RosterMatch
    exercises : mapping
        Exercise name -> :class:`~lib.grading.spec.Exercise` (or its points),
        one assignment column each, in this order.
    titles : mapping, optional
        Exercise name -> the Canvas column title, e.g.
        ``"Policy gradient exercises (4711)"`` to update assignment 4711;
        by default the exercise name (Canvas then creates the assignment).
    missing : str
        The cell of a student without a submission for an exercise: ``""``
        (Canvas leaves the grade alone) or ``"0"``.
    """
    if missing not in ("", "0"):
        raise ValueError(f"missing must be '' or '0', got {missing!r}")
    points = _points(exercises)
    titles = dict(titles or {})
    unknown = sorted(set(titles) - set(points))
    if unknown:
        raise ValueError(f"titles name exercises that are not graded: {', '.join(unknown)}")
    names = list(points)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow([*CANVAS_STUDENT_COLUMNS, *[titles.get(n, n) for n in names]])
    writer.writerow(["Points Possible", "", "", "", "", *[_fmt(points[n]) for n in names]])
    for s in match.roster.students:
        mine = match.by_student[s.student_id]
        cells = [_fmt(mine[n].total) if n in mine else missing for n in names]
        writer.writerow([s.name, s.canvas_id, s.student_id, s.sis_login_id, s.section, *cells])
    return buf.getvalue()


def _by_student_csv(match: RosterMatch, names: list[str], points: dict[str, float]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["student_id", "name", "email", "section", *names, "total", "maximum",
                     "statuses", "files"])
    maximum = sum(points.values())
    for s in match.roster.students:
        mine = match.by_student[s.student_id]
        total = sum(mine[n].total for n in names if n in mine)
        statuses = "; ".join(f"{n}: {mine[n].status}" if n in mine else f"{n}: no submission"
                             for n in names)
        files = "; ".join(mine[n].file for n in names if n in mine)
        writer.writerow([s.student_id, s.name, s.email, s.section,
                         *[_fmt(mine[n].total) if n in mine else "" for n in names],
                         _fmt(total), _fmt(maximum), statuses, files])
    return buf.getvalue()


def _report_text(match: RosterMatch) -> str:
    lines = [f"roster {match.roster.path}: {len(match.roster)} students"]
    lines.append(f"submissions that match no student: {len(match.unmatched)}")
    lines += [f"  {r.file}" for r in match.unmatched]
    lines.append(f"students with no submission: {len(match.missing)}")
    lines += [f"  {s.student_id}  {s.name}" for s in match.missing]
    if match.unplaced:
        lines.append(f"submissions of a student that answer no known exercise: "
                     f"{len(match.unplaced)}")
        lines += [f"  {s.student_id}  {r.file}  ({r.status})" for s, r in match.unplaced]
    return "\n".join(lines) + "\n"


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def write_roster_reports(results, roster, out_dir, exercises: Mapping[str, object], *,
                         titles: Mapping[str, str] | None = None,
                         missing: str = "") -> RosterMatch:
    """Write the grades keyed by student beside ``grades.csv``.

    Writes ``out_dir/grades_by_student.csv`` (one row per student: one column
    per exercise, total, maximum, statuses and files), ``out_dir/canvas.csv``
    (:func:`canvas_csv`) and ``out_dir/roster.txt`` (the submissions that match
    nobody and the students without a submission).

    Parameters
    ----------
    results : list of SubmissionResult
    roster : Roster, str or Path
        A read roster, or the path of its CSV file.
    out_dir : str or Path
    exercises : mapping
        Exercise name -> Exercise (or points): the columns, in order.
    titles, missing
        See :func:`canvas_csv`.

    Returns
    -------
    RosterMatch
        For the caller to print what did not match.
    """
    if not isinstance(roster, Roster):
        roster = read_roster(roster)
    match = match_roster(results, roster)
    canvas = canvas_csv(match, exercises, titles=titles, missing=missing)
    points = _points(exercises)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    _atomic_write(out_dir / "grades_by_student.csv", _by_student_csv(match, list(points), points))
    _atomic_write(out_dir / "canvas.csv", canvas)
    _atomic_write(out_dir / "roster.txt", _report_text(match))
    return match
