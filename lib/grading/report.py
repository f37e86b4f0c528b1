"""Write the grades: ``grades.csv`` for the batch, a Gradescope ``results.json`` per submission.

The files are written only after every kernel of the batch has been stopped, each
to a temporary name first and then renamed, so that nothing a submission wrote
into the output folder while it ran survives under these names.
"""

from __future__ import annotations

import csv
import io
import json
import os
import re
from pathlib import Path

from .runner import SubmissionResult

__all__ = ["gradescope_results", "write_reports", "fmt_points", "VISIBILITIES"]


def fmt_points(x: float) -> str:
    """Points as text: ``3`` rather than ``3.0``, else up to 4 decimals."""
    return f"{x:.4f}".rstrip("0").rstrip(".")


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


VISIBILITIES = ("visible", "hidden", "after_due_date", "after_published")
"""Gradescope's visibility values, for the hidden cases (``--hidden-visibility``)."""


def _case_line(c) -> str:
    mark = "passed" if c.passed else "failed"
    why = "" if c.passed else f": {c.message}"
    return f"{mark} ({fmt_points(c.score)}/{fmt_points(c.max_score)}) {c.name}{why}"


def gradescope_results(result: SubmissionResult, hidden_visibility: str = "after_due_date") -> dict:
    """The Gradescope autograder ``results.json`` content for one submission.

    Per question, one test with the question's ``score`` and ``max_score``, always
    ``visible``, whose ``output`` shows the public cases (those ``check`` runs) and
    how many hidden cases passed; then one test per hidden case, with its name,
    pass or fail and message, at ``hidden_visibility`` (by default after the due
    date, so that hidden cases cannot be probed by resubmitting). The top level
    keeps ``stdout_visibility`` hidden and records the status, the isolation mode
    and the submission's sha256 in ``extra_data``.

    Parameters
    ----------
    result : SubmissionResult
    hidden_visibility : {"visible", "hidden", "after_due_date", "after_published"}
    """
    if hidden_visibility not in VISIBILITIES:
        raise ValueError(f"hidden_visibility must be one of {VISIBILITIES}, got {hidden_visibility!r}")
    tests = []
    for q in result.questions:
        public = [c for c in q.cases if c.public]
        hidden = [c for c in q.cases if not c.public]
        lines = [_case_line(c) for c in public]
        lines.append(f"hidden cases: {sum(c.passed for c in hidden)} of {len(hidden)} passed")
        if q.failure:
            lines.append(q.failure)
        tests.append({
            "name": f"{q.id} · {q.title}",
            "score": q.score,
            "max_score": q.max_score,
            "status": "passed" if q.score == q.max_score else "failed",
            "output": "\n".join(lines),
            "visibility": "visible",
        })
        for k, c in enumerate(hidden, start=1):
            tests.append({
                "name": f"{q.id} · hidden case {k}: {c.name}",
                "status": "passed" if c.passed else "failed",
                "output": _case_line(c),
                "visibility": hidden_visibility,
            })
    summary = [f"status: {result.status}"] + result.messages
    return {
        "score": result.total,
        "execution_time": round(result.seconds, 3),
        "output": "\n".join(summary),
        "tests": tests,
        "visibility": "visible",
        "stdout_visibility": "hidden",
        "extra_data": {"status": result.status, "isolation": result.isolation,
                       "sha256": result.sha256},
    }


def _stem(path: str, taken: set[str]) -> str:
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", Path(path).stem) or "submission"
    name, k = stem, 2
    while name in taken:
        name, k = f"{stem}_{k}", k + 1
    taken.add(name)
    return name


def write_reports(results: list[SubmissionResult], out_dir,
                  hidden_visibility: str = "after_due_date") -> Path:
    """Write ``out_dir/grades.csv`` and ``out_dir/results/<name>.json``.

    The CSV has one row per submission: ``file``, ``exercise``, ``total``,
    ``maximum``, one column per question id (in exercise order, the union over the
    batch), ``status``, ``isolation`` (``sealed`` or ``limits-only``), ``message``
    and the path of the submission's results file. ``hidden_visibility`` is passed
    to :func:`gradescope_results`.

    Returns
    -------
    Path
        The CSV file.
    """
    out_dir = Path(out_dir)
    (out_dir / "results").mkdir(parents=True, exist_ok=True)
    qids: list[str] = []
    for r in results:
        for q in r.questions:
            if q.id not in qids:
                qids.append(q.id)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["file", "exercise", "total", "maximum", *qids, "status", "isolation", "message",
                     "results"])
    taken: set[str] = set()
    for r in results:
        json_path = out_dir / "results" / f"{_stem(r.file, taken)}.json"
        _atomic_write(json_path, json.dumps(gradescope_results(r, hidden_visibility), indent=1,
                                            ensure_ascii=False))
        scores = {q.id: fmt_points(q.score) for q in r.questions}
        writer.writerow([
            r.file, r.exercise or "", fmt_points(r.total), fmt_points(r.maximum),
            *[scores.get(q, "") for q in qids], r.status, r.isolation, " | ".join(r.messages)[:1000],
            str(json_path.relative_to(out_dir)),
        ])
    csv_path = out_dir / "grades.csv"
    _atomic_write(csv_path, buf.getvalue())
    return csv_path
