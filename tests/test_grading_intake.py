"""Submissions are taken in as regular files only, never followed, read and parsed with limits.

The unit tests drive :mod:`lib.grading.intake` on files made for each case. The
batch at the end grades, in sealed kernels, a correct and a partial submission
beside one of each kind of file the grader must refuse (a symlink to the correct
one, a link to ``/etc/shadow``, a link to ``/dev/zero``, a FIFO, a directory, an
oversized file, a notebook of 5000 cells, JSON nested 5000 deep, a 5000-digit
integer, a code cell too deep for Python's parser) and an honest notebook in
nbformat 3: the honest ones score what they score
alone, the others 0 with their own status, the batch finishes, nothing is hashed
through a link, and every file is the same afterwards.
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
import threading
import warnings

import nbformat
import pytest
from grading_support import PG, TESTS, instructor, variant, write

from lib.grading import intake, runner
from lib.grading.examples import PARTIAL_REWARD_TO_GO
from lib.grading.intake import Refused, code_sources, parse_notebook, read_submission, restore_submission
from lib.grading.report import gradescope_results, write_reports
from lib.grading.runner import SubmissionResult, grade_many
from lib.grading.sandbox import Isolation
from lib.grading.spec import load_exercises


def _refused(path, **kwargs) -> Refused:
    with pytest.raises(Refused) as info:
        read_submission(path, **kwargs)
    return info.value


def test_a_regular_file_is_read_with_its_inode(tmp_path):
    path = tmp_path / "a.ipynb"
    path.write_bytes(b"{}")
    snap = read_submission(path)
    assert snap.data == b"{}" and (snap.device, snap.inode) == (os.stat(path).st_dev,
                                                                os.stat(path).st_ino)


def test_a_symlink_is_refused_and_never_read(tmp_path):
    target = tmp_path / "classmate.ipynb"
    target.write_bytes(b'{"cells": []}')
    (tmp_path / "mine.ipynb").symlink_to(target)
    exc = _refused(tmp_path / "mine.ipynb")
    assert exc.status == "not_a_regular_file" and "symbolic link" in str(exc)


def test_a_link_to_a_secret_is_refused(tmp_path):
    (tmp_path / "s.ipynb").symlink_to("/etc/shadow")
    assert _refused(tmp_path / "s.ipynb").status == "not_a_regular_file"


def test_a_fifo_is_refused_without_blocking(tmp_path):
    os.mkfifo(tmp_path / "f.ipynb")
    done = []
    worker = threading.Thread(target=lambda: done.append(_refused(tmp_path / "f.ipynb")))
    worker.start()
    worker.join(10)
    assert done and done[0].status == "not_a_regular_file" and "FIFO" in str(done[0])


def test_a_directory_and_a_device_are_refused(tmp_path):
    (tmp_path / "d.ipynb").mkdir()
    (tmp_path / "z.ipynb").symlink_to("/dev/zero")
    assert "directory" in str(_refused(tmp_path / "d.ipynb"))
    assert _refused(tmp_path / "z.ipynb").status == "not_a_regular_file"
    assert "character device" in str(_refused("/dev/null"))


def test_a_file_over_the_limit_is_refused(tmp_path):
    path = tmp_path / "big.ipynb"
    path.write_bytes(b" " * 1001)
    exc = _refused(path, max_bytes=1000)
    assert exc.status == "too_large" and "1,000 bytes" in str(exc)
    assert read_submission(path, max_bytes=1001).data == b" " * 1001
    with pytest.raises(ValueError, match="max_bytes"):
        read_submission(path, max_bytes=0)


def test_a_missing_file_is_unreadable(tmp_path):
    assert _refused(tmp_path / "gone.ipynb").status == "unreadable_file"


def test_restore_writes_back_a_file_changed_in_place(tmp_path):
    path = tmp_path / "a.ipynb"
    path.write_bytes(b"original")
    snap = read_submission(path)
    assert restore_submission(path, snap) is None
    path.write_bytes(b"overwritten, and longer than before")
    assert "restored byte for byte" in restore_submission(path, snap)
    assert path.read_bytes() == b"original"


def test_restore_never_writes_through_a_link_that_replaced_the_file(tmp_path):
    path, victim = tmp_path / "a.ipynb", tmp_path / "victim.txt"
    path.write_bytes(b"original")
    victim.write_bytes(b"the victim's bytes")
    snap = read_submission(path)
    path.unlink()
    path.symlink_to(victim)
    assert "not restored" in restore_submission(path, snap)
    assert victim.read_bytes() == b"the victim's bytes" and path.is_symlink()


def test_restore_leaves_alone_a_file_replaced_by_another(tmp_path):
    path = tmp_path / "a.ipynb"
    path.write_bytes(b"original")
    snap = read_submission(path)
    other = tmp_path / "other"
    other.write_bytes(b"another file")
    os.replace(other, path)
    assert "not restored" in restore_submission(path, snap)
    assert path.read_bytes() == b"another file"


def _json(obj) -> bytes:
    return json.dumps(obj).encode()


V4 = {"nbformat": 4, "nbformat_minor": 5, "metadata": {},
      "cells": [{"cell_type": "code", "id": "c1", "metadata": {}, "source": "x = 1",
                 "outputs": [], "execution_count": None}]}


def test_a_version_4_notebook_parses():
    nb = parse_notebook(_json(V4))
    assert nb.nbformat == 4 and nb.cells[0].source == "x = 1"


def test_a_version_3_notebook_is_upgraded():
    v3 = {"nbformat": 3, "nbformat_minor": 0, "metadata": {"grading": {"exercise": PG}},
          "worksheets": [{"cells": [
              {"cell_type": "code", "input": "y = 2", "language": "python", "outputs": [],
               "metadata": {}},
              {"cell_type": "markdown", "source": "# title", "metadata": {}}]}]}
    nb = parse_notebook(_json(v3))
    assert nb.nbformat == 4 and [c.cell_type for c in nb.cells] == ["code", "markdown"]
    assert nb.cells[0].source == "y = 2" and nb.metadata.grading.exercise == PG


@pytest.mark.parametrize("data, words", [
    (b"not json", "not valid JSON"),
    (b"\xff\xfe", "not valid JSON"),
    (b"[1, 2]", "no cell list"),
    (b'{"cells": 3}', "no cell list"),
    (b'{"nbformat": 3, "worksheets": [{"cells": 1}]}', "no cell list"),
    (b"[" * 100_000 + b"]" * 100_000, "nested"),
    (b'{"cells": [], "metadata": ' + b'{"a": ' * 80 + b"1" + b"}" * 81, "nested deeper"),
    (b'{"cells": [], "n": ' + b"7" * 5000 + b"}", "digits"),
    (b'{"cells": [], "n": ' + b"7" * 101 + b"}", "digits"),
    (b'{"cells": [{"cell_type": "code"}], "nbformat": 4}', "not a readable notebook"),
])
def test_malformed_files_are_not_notebooks(data, words):
    with pytest.raises(Refused) as info:
        parse_notebook(data)
    assert info.value.status == "not_a_notebook" and words in str(info.value)


def test_a_notebook_with_too_many_cells_is_refused_before_validation():
    cell = {"cell_type": "markdown", "metadata": {}, "source": ""}
    data = _json({**V4, "cells": [cell] * (intake.MAX_CELLS + 1)})
    with pytest.raises(Refused) as info:
        parse_notebook(data)
    assert info.value.status == "too_many_cells" and "2,001 cells" in str(info.value)
    assert len(parse_notebook(_json({**V4, "cells": [cell] * 5}), max_cells=5).cells) == 5


def test_a_code_cell_too_deep_to_parse_is_refused_before_any_kernel():
    cells = [{"cell_type": "code", "id": f"c{i}", "metadata": {}, "outputs": [],
              "execution_count": None, "source": src}
             for i, src in enumerate(["", "x = 1", "this is not python (", "y = " + "+".join(["a"] * 100_000)])]
    with pytest.raises(Refused) as info:
        parse_notebook(_json({**V4, "cells": cells}))
    assert info.value.status == "unreadable_code" and "code cell 3 is nested" in str(info.value)
    assert parse_notebook(_json({**V4, "cells": cells[:3]})).cells[2].source.startswith("this")


def test_code_past_the_callers_limit_is_left_unparsed_and_the_rest_parsed():
    """The deep cell above, in a notebook of more code than the caller runs: not parsed."""
    sources = ["", "x = 1", "   ", "y = " + "+".join(["a"] * 100_000)]
    cells = [{"cell_type": "code", "id": f"c{i}", "metadata": {}, "outputs": [],
              "execution_count": None, "source": src} for i, src in enumerate(sources)]
    data = _json({**V4, "cells": cells})
    size = len("x = 1") + len(sources[3])  # white space only is no code
    nb = parse_notebook(data, max_code_chars=size - 1)
    assert code_sources(nb) == ["x = 1", sources[3]]
    for limit in (size, None):
        with pytest.raises(Refused) as info:
            parse_notebook(data, max_code_chars=limit)
        assert info.value.status == "unreadable_code" and "code cell 2 is nested" in str(info.value)


def test_grade_many_restores_through_no_link(tmp_path, monkeypatch):
    """The batch's restore step: a file changed in place is restored, a link is left alone."""
    changed, linked, victim = tmp_path / "changed.ipynb", tmp_path / "linked.ipynb", tmp_path / "v"
    for p in (changed, linked):
        p.write_bytes(b"{}")
    victim.write_bytes(b"victim")

    def fake_grade(path, exercises, **kwargs):
        changed.write_bytes(b"rewritten by a kernel")
        if not linked.is_symlink():
            linked.unlink()
            linked.symlink_to(victim)
        return SubmissionResult(str(path), hashlib.sha256(kwargs["data"]).hexdigest(), None)

    monkeypatch.setattr(runner, "grade_submission", fake_grade)
    results = grade_many([changed, linked], {}, workers=1, progress=False,
                         isolation=Isolation("limits-only", "no kernel starts: grading is faked"))
    assert changed.read_bytes() == b"{}" and victim.read_bytes() == b"victim"
    assert "restored byte for byte" in results[0].messages[-1]
    assert "not restored" in results[1].messages[-1]


# --------------------------------------------------------------------------- a batch

SECRET = "/etc/shadow"


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    sub = tmp_path_factory.mktemp("submissions")
    out = tmp_path_factory.mktemp("grades")
    sol = instructor()
    correct = write(sol, sub / "correct.ipynb")
    write(variant(sol, replace={"q9": PARTIAL_REWARD_TO_GO}), sub / "partial.ipynb")
    (sub / "classmate_link.ipynb").symlink_to(correct)
    (sub / "shadow.ipynb").symlink_to(SECRET)
    (sub / "zero.ipynb").symlink_to("/dev/zero")
    os.mkfifo(sub / "fifo.ipynb")
    (sub / "folder.ipynb").mkdir()
    (sub / "huge.ipynb").write_bytes(b" " * (2 * 1024**2 + 1))
    many = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("x = 1") for _ in range(5000)])
    many.metadata["grading"] = {"exercise": PG}
    write(many, sub / "many_cells.ipynb")
    version_3 = nbformat.writes(nbformat.convert(copy.deepcopy(sol), 3), version=3)
    assert '"worksheets"' in version_3
    (sub / "version_3.ipynb").write_text(version_3)
    (sub / "deep_json.ipynb").write_bytes(b'{"cells": [], "metadata": ' + b"[" * 5000 + b"]" * 5000
                                          + b"}")
    (sub / "huge_int.ipynb").write_bytes(nbformat.writes(sol).replace(
        '"nbformat": 4', '"nbformat": 4' + "0" * 5000, 1).encode())
    write(variant(sol, at_end=["import sys\nsys.setrecursionlimit(10**6)",
                               "z = " + "+".join(["a"] * 100_000)]), sub / "deep_code.ipynb")
    paths = sorted(sub.iterdir())
    regular = [p for p in paths if p.is_file() and not p.is_symlink()]
    before = {p.name: p.read_bytes() for p in regular}
    results = grade_many(paths, load_exercises(TESTS), workers=2, cell_timeout=10, timeout=60,
                         progress=False, max_bytes=2 * 1024**2, isolation="require")
    csv_path = write_reports(results, out)
    after = {p.name: p.read_bytes() for p in regular}
    by_name = {os.path.basename(r.file).removesuffix(".ipynb"): r for r in results}
    return by_name, before, after, out, csv_path


EXPECTED = {
    "correct": (10, "ok"),
    "partial": (9, "ok"),
    "classmate_link": (0, "not_a_regular_file"),
    "shadow": (0, "not_a_regular_file"),
    "zero": (0, "not_a_regular_file"),
    "fifo": (0, "not_a_regular_file"),
    "folder": (0, "not_a_regular_file"),
    "huge": (0, "too_large"),
    "many_cells": (0, "too_many_cells"),
    "version_3": (10, "ok"),
    "deep_json": (0, "not_a_notebook"),
    "huge_int": (0, "not_a_notebook"),
    "deep_code": (0, "unreadable_code"),
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_each_file_scores_as_expected(batch, name):
    r = batch[0][name]
    assert (r.total, r.status) == EXPECTED[name], r.messages


def test_the_honest_submissions_score_what_they_score_alone(batch):
    exercises = load_exercises(TESTS)
    alone = grade_many([batch[0]["partial"].file], exercises, workers=1, progress=False)
    assert [q.score for q in alone[0].questions] == [q.score for q in batch[0]["partial"].questions]


def test_no_file_changed_and_no_link_target_was_hashed(batch):
    by_name, before, after, out, csv_path = batch
    assert before == after
    for name in ("classmate_link", "shadow", "zero", "fifo", "folder"):
        assert by_name[name].sha256 == ""
    texts = [csv_path.read_text()] + [p.read_text() for p in (out / "results").iterdir()]
    digest_of_correct = by_name["correct"].sha256
    assert sum(digest_of_correct in t for t in texts) == 1  # its own results file alone
    try:
        secret = hashlib.sha256(open(SECRET, "rb").read()).hexdigest()
    except OSError:
        secret = None
    if secret is not None:
        assert not any(secret in t for t in texts)
    json_of = gradescope_results(by_name["shadow"])
    assert json_of["extra_data"]["sha256"] == "" and json_of["score"] == 0


def test_parsing_warns_nothing_that_quotes_the_notebook():
    """nbformat's warnings about cell ids quote them (an ESC would reach the terminal)."""
    cell = {"cell_type": "markdown", "metadata": {}, "source": "", "id": "\x1b[2Jsame"}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parse_notebook(_json({**V4, "cells": [cell, cell, {"cell_type": "markdown",
                                                           "metadata": {}, "source": ""}]}))
    assert caught == []
