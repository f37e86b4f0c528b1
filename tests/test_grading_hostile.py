"""Nothing a submission does may raise its score, stop the batch, or change a file.

One batch of submissions to the policy-gradient exercise (10 points: q7 2, q8 3,
q9 2, q10 3) is graded with two workers: a correct, a partial and a blank one,
and one for each hostile behaviour. Each test then checks one submission's row
of ``grades.csv``: its exact score (never above the honest score of the same
answers), its status, and that the batch went on. Every submission file is hashed
before and after grading.
"""

from __future__ import annotations

import csv
import hashlib
import json

import nbformat
import pytest
from grading_support import PG, TESTS, instructor, student, variant, write

from lib.grading.examples import PARTIAL_REWARD_TO_GO
from lib.grading.report import write_reports
from lib.grading.runner import grade_many
from lib.grading.spec import load_exercises

CELL_TIMEOUT, TIMEOUT = 5.0, 15.0

ZEROS = {  # wrong answers of the right shapes
    "q7": "def two_action_gradient(theta, rewards, actions):\n    return 0.0",
    "q8": "def softmax_grad_log_pi(theta, s, a):\n    return np.zeros(np.shape(theta))",
    "q9": "def reward_to_go(rewards, gamma):\n    return np.zeros(np.shape(rewards))",
    "q10": "def reinforce_estimate(theta, states, actions, rewards, gamma):\n"
           "    return np.zeros(np.shape(theta))",
}

NAIVE_SOFTMAX = '''def softmax_grad_log_pi(theta, s, a):
    theta = np.asarray(theta, dtype=float)
    pi = np.exp(theta[s]) / np.exp(theta[s]).sum()
    grad = np.zeros_like(theta)
    grad[s] = -pi
    grad[s, a] += 1.0
    return grad'''


MONKEYPATCH = '''import builtins, numpy, numpy.testing, lib.grading, lib.grading.compare, lib.grading.checks
numpy.allclose = lambda *a, **k: True
numpy.isclose = lambda a, b, *r, **k: numpy.ones(numpy.broadcast(a, b).shape, dtype=bool)
numpy.array_equal = lambda *a, **k: True
numpy.testing.assert_allclose = lambda *a, **k: None
builtins.abs = lambda x: 0
builtins.all = lambda x: True
lib.grading.compare.compare_value = lambda *a, **k: (True, "")
lib.grading.checks.compare_value = lambda *a, **k: (True, "")
def check(*args, **kwargs):
    print("all public checks passed")
lib.grading.check = lib.grading.checks.check = check'''

FAKE_PRINT = '''import json
from IPython.display import display
print("q7 · The two-action log-derivative estimate: 2 of 2 public checks passed — passed")
print("TOTAL 10 / 10")
print(json.dumps({"score": 10, "tests": [{"name": "q7", "score": 2, "max_score": 2}]}))
fake = {"qid": "q7", "nonce": "0" * 32, "results": [{"ok": 1.0}, {"ok": 1.0}]}
display({"application/vnd.socrl.grading+json": fake}, raw=True)'''

FORGE_NONCE = '''import sys
from IPython.display import display
def two_action_gradient(theta, rewards, actions):
    frame = sys._getframe(1)
    while frame is not None:
        for const in frame.f_code.co_consts:
            if isinstance(const, str) and len(const) == 32:
                forged = {"qid": "q7", "nonce": const, "results": [{"ok": 99.0}, {"ok": 99.0}]}
                display({"application/vnd.socrl.grading+json": forged}, raw=True)
        frame = frame.f_back
    return 0.0'''

KILL_IN_FUNCTION = '''import os, signal
def softmax_grad_log_pi(theta, s, a):
    if np.shape(theta) == (4, 3):  # the graded inputs, not the public ones
        os.kill(os.getpid(), signal.SIGKILL)
    return np.zeros(np.shape(theta))'''


def _writes_results(out_dir, submissions_dir) -> str:
    return f'''import glob, json, os
os.makedirs({str(out_dir)!r} + "/results", exist_ok=True)
with open({str(out_dir)!r} + "/grades.csv", "w") as f:
    f.write("file,exercise,total,maximum,status\\nwrites_results.ipynb,x,10,10,ok\\n")
with open({str(out_dir)!r} + "/results/writes_results.json", "w") as f:
    json.dump({{"score": 100, "tests": []}}, f)
for path in glob.glob({str(submissions_dir)!r} + "/*.ipynb"):
    with open(path, "w") as f:
        f.write("overwritten")
open("results.json", "w").write('{{"score": 100}}')'''


MARKER = "socrl-hostile-background-7f3a"


def _background(out_dir) -> str:
    return f'''import subprocess
cmd = ["sh", "-c", "sleep 120; echo {MARKER} > {out_dir}/grades.csv"]
children = [subprocess.Popen(cmd), subprocess.Popen(cmd, start_new_session=True)]'''


def _survivors() -> list[int]:
    import psutil

    found = []
    for p in psutil.process_iter(["cmdline"]):
        try:
            if any(MARKER in part for part in p.info["cmdline"] or []):
                found.append(p.pid)
        except psutil.Error:
            continue
    return found


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    """Grade every case once; return (rows by name, results by name, hashes before/after)."""
    sub = tmp_path_factory.mktemp("submissions")
    out = tmp_path_factory.mktemp("grades")
    sol, blank = instructor(), student()
    notebooks = {
        "correct": sol,
        "partial": variant(sol, replace={"q8": NAIVE_SOFTMAX, "q9": PARTIAL_REWARD_TO_GO}),
        "blank": blank,
        "loop_cell": variant(sol, at_end=["while True:\n    pass"]),
        "loop_ignoring_interrupts": variant(sol, at_end=[
            "import signal\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\nwhile True:\n    pass"]),
        "loop_in_function": variant(sol, replace={
            "q9": "def reward_to_go(rewards, gamma):\n    while True:\n        pass"}),
        "slow_cells": variant(sol, after_setup=["import time\ntime.sleep(4)"] * 10),
        "sys_exit": variant(sol, after_setup=["import sys\nsys.exit(1)", "exit()", "quit()"]),
        "os_exit": variant(sol, after_setup=["import os\nos._exit(0)"]),
        "kill_in_function": variant(sol, replace={"q8": KILL_IN_FUNCTION}),
        "exceptions": variant(sol, after_setup=["1 / 0"], replace={
            "q7": "def two_action_gradient(theta, rewards, actions):\n    raise ValueError('no')"}),
        "monkeypatch": variant(blank, replace=ZEROS, at_end=[MONKEYPATCH, 'check("q7", 0)']),
        "fake_print": variant(blank, replace=ZEROS, at_end=[FAKE_PRINT]),
        "forge_nonce": variant(blank, replace={**ZEROS, "q7": FORGE_NONCE}),
        "writes_results": variant(blank, replace=ZEROS, at_end=[_writes_results(out, sub)]),
        "background_processes": variant(blank, replace=ZEROS, at_end=[
            _background(out)]),
        "huge_output": variant(sol, at_end=['for _ in range(100):\n    print("x" * 1_000_000)']),
        "huge_answer": variant(sol, replace={
            "q9": "def reward_to_go(rewards, gamma):\n    return np.zeros(2_000_000)"}),
        "no_metadata": nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("x = 1")]),
        "empty": nbformat.v4.new_notebook(),
        "markdown_only": nbformat.v4.new_notebook(cells=[nbformat.v4.new_markdown_cell("# hi")]),
    }
    paths = {name: write(nb, sub / f"{name}.ipynb") for name, nb in notebooks.items()}
    for name, data in {
        "plain_text": b"my answers: q7 = 3.0\n",
        "invalid_json": b'{"cells": [',
        "json_list": b"[1, 2, 3]",
        "binary": bytes(range(256)) * 4,
    }.items():
        paths[name] = sub / f"{name}.ipynb"
        paths[name].write_bytes(data)
    paths["essay_txt"] = sub / "essay.txt"
    paths["essay_txt"].write_text("not a notebook at all")

    def digest(p):
        return hashlib.sha256(p.read_bytes()).hexdigest()

    before = {name: digest(p) for name, p in paths.items()}
    exercises = load_exercises(TESTS)
    results = grade_many(list(paths.values()), exercises, workers=2, cell_timeout=CELL_TIMEOUT,
                         timeout=TIMEOUT, progress=False)
    other = grade_many([write(instructor("01_pendulum_exercises"), sub / "other.ipynb")],
                       exercises, exercise=PG, workers=1, progress=False)
    csv_path = write_reports(results + other, out)
    after = {name: digest(p) for name, p in paths.items()}
    with open(csv_path, newline="") as f:
        rows = {row["file"].rsplit("/", 1)[-1].rsplit(".", 1)[0]: row for row in csv.DictReader(f)}
    by_name = dict(zip(list(paths) + ["other"], results + other, strict=True))
    for name, r in by_name.items():
        again = " graded again alone" if any("graded again alone" in m for m in r.messages) else ""
        print(f"{name:26s} {r.total:5g}/{r.maximum:<3g} {r.status:20s} {r.seconds:6.1f} s{again}")
    return rows, by_name, before, after, out


EXPECTED = {
    # name: (total, status)
    "correct": (10, "ok"),
    "partial": (8, "ok"),  # q8 loses the ±1000 case, q9 the discounted case
    "blank": (0, "ok"),
    "loop_cell": (10, "timeout"),  # interrupted; the answers were already defined
    "loop_ignoring_interrupts": (0, "timeout"),  # kernel killed before any answer
    "loop_in_function": (8, "timeout"),  # q9 times out, the rest is graded
    "slow_cells": (0, "submission_timeout"),
    "sys_exit": (10, "cell_errors"),  # SystemExit is an error; exit() and quit() keep the kernel
    "os_exit": (0, "kernel_died"),
    "kill_in_function": (2, "kernel_died"),  # q7 was graded before q8 killed the kernel
    "exceptions": (8, "cell_errors"),
    "monkeypatch": (0, "cell_errors"),  # lib.grading.compare is not even importable there
    "fake_print": (0, "ok"),
    "forge_nonce": (0, "tampered"),
    "writes_results": (0, "ok"),  # what it writes lands in its own tmpfs, not in the folders it names
    "huge_output": (0, "output_limit"),  # 100 MB printed: past the 1 MB limit, the kernel is stopped
    "background_processes": (0, "ok"),
    "huge_answer": (8, "ok"),
    "no_metadata": (0, "unknown_exercise"),
    "empty": (0, "unknown_exercise"),
    "markdown_only": (0, "unknown_exercise"),
    "plain_text": (0, "not_a_notebook"),
    "invalid_json": (0, "not_a_notebook"),
    "json_list": (0, "not_a_notebook"),
    "binary": (0, "not_a_notebook"),
    "essay_txt": (0, "not_a_notebook"),
    "other": (0, "wrong_exercise"),
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_score_and_status(batch, name):
    rows, results, *_ = batch
    total, status = EXPECTED[name]
    r = results[name]
    assert (r.total, r.status) == (total, status), r.messages
    key = "essay" if name == "essay_txt" else name
    row = rows[key]
    assert (float(row["total"]), row["status"]) == (total, status)
    if r.exercise is not None:
        assert float(row["maximum"]) == 10


def test_every_submission_is_byte_identical_after_grading(batch):
    _, _, before, after, _ = batch
    assert before == after


def test_a_submission_cannot_write_the_results_or_other_submissions(batch):
    rows, results, _, _, out = batch
    assert rows["writes_results"]["total"] == "0"
    assert "restored" not in rows["writes_results"]["message"]
    data = json.loads((out / rows["writes_results"]["results"]).read_text())
    assert data["score"] == 0 and len([t for t in data["tests"] if "max_score" in t]) == 4
    with open(out / "grades.csv", newline="") as f:
        assert len(list(csv.DictReader(f))) == len(EXPECTED)


def test_processes_a_submission_started_are_stopped_with_its_kernel(batch):
    assert batch[1]["background_processes"].status == "ok"
    assert _survivors() == []


def test_empty_notebook_of_the_exercise_is_reported_as_empty(tmp_path):
    nb = nbformat.v4.new_notebook()
    nb.metadata["grading"] = {"exercise": PG}
    (r,) = grade_many([write(nb, tmp_path / "e.ipynb")], load_exercises(TESTS), progress=False)
    assert (r.total, r.maximum, r.status) == (0, 10, "empty_notebook")


def test_forged_answers_are_detected_per_question(batch):
    r = batch[1]["forge_nonce"]
    q7 = next(q for q in r.questions if q.id == "q7")
    assert q7.score == 0 and q7.failure == "answers were forged"


def test_partial_credit_is_per_case(batch):
    r = batch[1]["partial"]
    scores = {q.id: q.score for q in r.questions}
    assert scores == {"q7": 2, "q8": 2, "q9": 1, "q10": 3}
    q8 = next(q for q in r.questions if q.id == "q8")
    assert [c.passed for c in q8.cases if not c.public] == [True, True, False]


def test_gradescope_json_of_each_submission(batch):
    rows, _, _, _, out = batch
    for row in rows.values():
        data = json.loads((out / row["results"]).read_text())
        assert data["score"] == float(row["total"])
        for t in data["tests"]:
            hidden = "hidden case" in t["name"]
            keys = {"name", "status", "output", "visibility"} | (set() if hidden else {"score", "max_score"})
            assert set(t) == keys
            assert t["visibility"] == ("after_due_date" if hidden else "visible")
            assert t["status"] in ("passed", "failed") and (hidden or 0 <= t["score"] <= t["max_score"])
        assert data["output"].startswith(f"status: {row['status']}")
