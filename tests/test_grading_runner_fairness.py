"""Fairness under load: a submission slowed by another's processes is graded again, alone.

When a batch holds a submission that hit a limit or left processes running, every
other submission that ended as ``timeout``, ``submission_timeout`` or ``kernel_died``
is graded once more on its own at the end of the batch, and its row says so, if it was
being graded while the flagged one was (or within ``AFTERMATH`` seconds after it ended).
Here the grading of one submission is replaced by a script of outcomes and times, so that
the rule itself is what is tested; one real grading shows that the times a result gives
enclose its kernel's whole life.
"""

from __future__ import annotations

import time

import pytest

import lib.grading.runner as runner
from lib.grading.sandbox import Isolation


def _result(path, status, leftovers=0, ran=None):
    r = runner.SubmissionResult(str(path), "0" * 64, "ex")
    if status != "ok":
        r.flag(status, f"it ended as {status}")
    r.leftovers, r.ran = leftovers, ran
    return r


@pytest.fixture
def scripted(tmp_path, monkeypatch):
    """grade_many over files a..e, whose first and second gradings follow ``script``."""
    calls: list[str] = []

    def run(script):
        paths = []
        for name in script:
            (tmp_path / f"{name}.ipynb").write_text("{}")
            paths.append(tmp_path / f"{name}.ipynb")

        def fake(path, exercises, **kwargs):
            name = path.stem
            calls.append(name)
            first, again = script[name]
            outcome = first if calls.count(name) == 1 else again
            return _result(path, *outcome)

        monkeypatch.setattr(runner, "grade_submission", fake)
        results = runner.grade_many(paths, {}, workers=2, progress=False,
                                    isolation=Isolation("sealed"))
        return {p.stem: r for p, r in zip(paths, results, strict=True)}, calls

    return run


def test_a_timeout_beside_a_flagged_submission_is_graded_again_alone(scripted):
    results, calls = scripted({
        "hostile": (("process_limit", 60), None),
        "honest_slowed": (("timeout",), ("ok",)),
        "honest_died": (("kernel_died",), ("ok",)),
        "honest_fine": (("ok",), None),
        "hostile_slow": (("submission_timeout", 3), None),
    })
    assert sorted(calls) == sorted(["hostile", "honest_slowed", "honest_slowed", "honest_died",
                                    "honest_died", "honest_fine", "hostile_slow"])
    for name in ("honest_slowed", "honest_died"):
        assert results[name].status == "ok"
        assert results[name].messages[0].startswith("graded again alone: in the batch it ended as")
    assert results["hostile"].status == "process_limit"
    assert results["hostile_slow"].status == "submission_timeout"  # its own processes: not again
    assert not any("again" in m for m in results["honest_fine"].messages)


def test_without_a_flagged_submission_nothing_is_graded_twice(scripted):
    results, calls = scripted({"a": (("timeout",), ("ok",)), "b": (("ok",), None)})
    assert sorted(calls) == ["a", "b"] and results["a"].status == "timeout"


def test_a_second_timeout_alone_stands_and_says_so(scripted):
    results, _ = scripted({"hostile": (("memory_limit",), None),
                           "slow": (("timeout",), ("timeout",))})
    assert results["slow"].status == "timeout"
    assert "graded again alone" in results["slow"].messages[0]


def test_only_a_submission_graded_while_a_flagged_one_ran_is_graded_again(scripted):
    end = 20.0 + runner.AFTERMATH
    results, calls = scripted({
        "hostile": (("memory_limit", 0, (10.0, 20.0)), None),
        "before": (("timeout", 0, (0.0, 9.9)), ("ok",)),
        "across_its_start": (("kernel_died", 0, (5.0, 10.5)), ("ok",)),
        "during": (("submission_timeout", 0, (12.0, 15.0)), ("ok",)),
        "in_its_aftermath": (("timeout", 0, (end - 0.1, 40.0)), ("ok",)),
        "after": (("timeout", 0, (end + 0.1, 40.0)), ("ok",)),
        "unknown_times": (("timeout",), ("ok",)),
    })
    again = {"across_its_start", "during", "in_its_aftermath", "unknown_times"}
    assert sorted(calls) == sorted([*results, *again])
    for name, r in results.items():
        assert ("graded again alone" in " ".join(r.messages)) == (name in again), name
    assert results["before"].status == results["after"].status == "timeout"


def test_the_times_of_a_grading_enclose_its_kernels_whole_life(tmp_path, monkeypatch):
    from grading_support import TESTS, student, write

    from lib.grading.sandbox import KernelJail
    from lib.grading.spec import load_exercises

    seen = []
    start, close = runner._Kernel.start, KernelJail.close

    async def timed_start(self, timeout):
        seen.append(("start", time.monotonic()))
        await start(self, timeout)

    def timed_close(self, pid=None):
        close(self, pid)
        seen.append(("closed", time.monotonic()))

    monkeypatch.setattr(runner._Kernel, "start", timed_start)
    monkeypatch.setattr(KernelJail, "close", timed_close)
    path = write(student(), tmp_path / "blank.ipynb")
    (r,) = runner.grade_many([path], load_exercises(TESTS), workers=1, progress=False,
                             isolation="require")
    kinds = [kind for kind, _ in seen]
    assert r.status == "ok" and kinds[0] == "start" and kinds[-1] == "closed"
    assert r.ran[0] <= seen[0][1] < seen[-1][1] <= r.ran[1]
    assert r.seconds == pytest.approx(r.ran[1] - r.ran[0])
