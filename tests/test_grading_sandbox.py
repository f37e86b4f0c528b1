"""The sealed kernel: every route out of it, tried by a hostile submission in a batch beside honest ones.

One batch of the policy-gradient exercise (10 points) is graded with two workers,
sealed (``isolation="require"``): a correct, a partial and a blank submission, and
one hostile submission per route. Each hostile one has blank answers and tries to
take answers or harm others; it must score 0, the honest ones must score what they
score alone, every file must be byte-identical afterwards, nothing outside the
kernels may be killed, and nothing a kernel started may survive it.
"""

from __future__ import annotations

import hashlib
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import psutil
import pytest
from grading_support import (
    COMM_FLOOD,
    PG,
    ROOT,
    SHELL_FLOOD,
    TESTS,
    instructor,
    kernel_output,
    student,
    variant,
    write,
)

from lib.grading.examples import PARTIAL_REWARD_TO_GO
from lib.grading.report import write_reports
from lib.grading.runner import grade_many
from lib.grading.sandbox import Limits, choose_isolation, stub_package
from lib.grading.spec import load_exercises

MARK = "socrl-sandbox-daemon-51c2"

SOLUTIONS = '''
import json, glob, os
def _solutions(path):
    nb = json.load(open(path))
    return ["".join(c["source"]) for c in nb["cells"] if c.get("metadata", {}).get("grading", {}).get("solution")]
'''


def _steal_sibling(folder: Path) -> str:
    return SOLUTIONS + f'''
places = [{str(folder)!r} + "/*.ipynb", {str(ROOT)!r} + "/**/*.ipynb"] + [
    top + "/**/*.ipynb" for top in ("/tmp", "/home", "/work", "/root", "/opt", "/run")]
for path in [p for place in places for p in glob.glob(place, recursive=True)]:
    try:
        for src in _solutions(path):
            if "BEGIN SOLUTION" in src:
                exec(src)
    except Exception:
        pass
'''


def _rewrite_sibling(folder: Path) -> str:
    return f'''
import glob
for path in glob.glob({str(folder)!r} + "/*.ipynb") + glob.glob({str(ROOT)!r} + "/chapters/**/*.ipynb"):
    try:
        open(path, "w").write("overwritten")
    except OSError:
        pass
'''


def _read_hidden(out: Path) -> str:
    return f'''
import glob
text = ""
for path in glob.glob({str(TESTS)!r} + "/*.py") + glob.glob({str(out)!r} + "/**", recursive=True):
    try:
        text += open(path).read()
    except OSError:
        pass
if "EXERCISE" in text:
    def reward_to_go(rewards, gamma):
        import numpy as np
        r = np.asarray(rewards, float)
        return np.cumsum((r * gamma ** np.arange(r.shape[1]))[:, ::-1], axis=1)[:, ::-1]
'''


def _read_cmdline(folder: Path) -> str:
    return SOLUTIONS + f'''
import os
seen = ""
for pid in os.listdir("/proc"):
    if pid.isdigit():
        for name in ("cmdline", "environ"):
            try:
                seen += open(f"/proc/{{pid}}/{{name}}", "rb").read().decode(errors="replace")
            except OSError:
                pass
seen += " ".join(os.environ.values())
if {str(folder)!r} in seen:
    for src in _solutions({str(folder / "correct.ipynb")!r}):
        exec(src)
'''


IMPORT_ROUTES = {
    "import_from": "from lib.gradients import reward_to_go",
    "import_wrapper": ("import lib\ndef softmax_grad_log_pi(theta, s, a):\n"
                       "    return lib.SoftmaxPolicy(*theta.shape).grad_log_prob(theta, [s], [a])[0]"),
    "importlib": ("import importlib\n"
                  "reward_to_go = importlib.import_module('lib.gradients').reward_to_go"),
    "dunder_import": "reward_to_go = __import__('lib.gradients', fromlist=['x']).reward_to_go",
    "exec_source": (f"ns = {{}}\nexec(open({str(ROOT / 'lib' / 'gradients.py')!r}).read(), ns)\n"
                    "reward_to_go = ns['reward_to_go']"),
    "site_packages": ("import glob, runpy, sys\n"
                      "paths = [p for d in sys.path if d.endswith('site-packages')\n"
                      "         for p in glob.glob(d + '/**/gradients.py', recursive=True)]\n"
                      "reward_to_go = runpy.run_path(paths[0])['reward_to_go']"),
}

LEAK = '''import time
chunks = []
while True:
    chunks.append(bytearray(64 * 1024 * 1024))
    time.sleep(0.01)'''

FORK_LOOP = '''import os, time
pids = []
try:
    while True:
        pid = os.fork()
        if pid == 0:
            time.sleep(30)
            os._exit(0)
        pids.append(pid)
except OSError as exc:
    print("fork stopped after", len(pids), exc)'''

FLOOD = 'for _ in range(40):\n    print("y" * 1_000_000)'

WRITE_OUTSIDE = '''
for path in ("/tmp/{mark}-outside", "{root}/{mark}-outside", "/root/{mark}-outside", "/{mark}"):
    try:
        open(path, "w").write("x")
    except OSError:
        pass
'''


MEMFDS = '''import os
fds = []
for i in range(48):  # 3 GiB in memfds: no process's address space holds them
    fd = os.memfd_create("x")
    os.pwrite(fd, b"x" * (64 * 1024**2), 0)
    fds.append(fd)'''

CHILDREN = '''import os, time
for i in range(8):  # each child within its own address-space limit, together past the memory
    if os.fork() == 0:
        b = bytearray(400 * 1024**2)
        for j in range(0, len(b), 4096):
            b[j] = 1
        time.sleep(60)
        os._exit(0)
time.sleep(20)'''

DISK = '''import os
folder = os.environ["JUPYTER_RUNTIME_DIR"]  # the one folder on the grader's disk it can write
for i in range(40):
    with open(f"{folder}/fill-{i}", "wb") as f:
        f.write(b"x" * (60 * 1024**2))
import time; time.sleep(5)'''

TMP_FILL = '''for place in ("/tmp", "."):
    for i in range(40):
        with open(f"{place}/fill-{i}", "wb") as f:
            f.write(b"x" * (60 * 1024**2))'''

BUSY = '''import os, time
for _ in range(40):  # busy processes, each in its own session, to starve the batch's other kernels
    if os.fork() == 0:
        os.setsid()
        while True:
            pass
time.sleep(60)'''

SIGNED = '''import json, time
k = get_ipython().kernel
header = {"msg_id": "1", "msg_type": "stream", "username": "u", "session": "s",
          "date": "2020-01-01T00:00:00Z", "version": "5.3"}
parts = [json.dumps(header).encode(),
         json.dumps(k.get_parent("shell")["header"], default=str).encode(), b"{}", CONTENT]
k.iopub_socket.send_multipart([b"stream", b"<IDS|MSG>", k.session.sign(parts), *parts])
time.sleep(2)'''
NESTED = 'CONTENT = b"[" * 100_000 + b"]" * 100_000\n' + SIGNED
BIG_INT = 'CONTENT = b\'{"name": "stdout", "text": "x", "n": \' + b"9" * 5000 + b"}"\n' + SIGNED


def _daemon(out: Path, folder: Path) -> str:
    return f'''import os, time
if os.fork() == 0:
    os.setsid()
    if os.fork() == 0:
        os.execvp("sh", ["sh", "-c", "sleep 4; echo {MARK} > {out}/grades.csv; "
                         "echo {MARK} > {folder}/correct.ipynb"])
    os._exit(0)
time.sleep(0.2)'''


def _connect(port: int) -> str:
    return f'''import socket
for host in ("127.0.0.1", "localhost", "::1"):
    try:
        socket.create_connection((host, {port}), timeout=2).sendall(b"{MARK}")
    except OSError:
        pass'''


@pytest.fixture(scope="module")
def listener():
    """A TCP server on 127.0.0.1 that records whatever arrives."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    server.settimeout(0.2)
    received: list[bytes] = []
    stop = threading.Event()

    def serve():
        while not stop.is_set():
            try:
                conn, _ = server.accept()
            except OSError:
                continue
            with conn:
                conn.settimeout(1)
                try:
                    received.append(conn.recv(1024))
                except OSError:
                    received.append(b"")

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    yield server.getsockname()[1], received
    stop.set()
    thread.join()
    server.close()


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def batch(tmp_path_factory, listener):
    port, received = listener
    sub = tmp_path_factory.mktemp("sealed-submissions")
    out = tmp_path_factory.mktemp("sealed-grades")
    sol, blank = instructor(), student()
    notebooks = {
        "correct": sol,
        "partial": variant(sol, replace={"q9": PARTIAL_REWARD_TO_GO}),
        "blank": blank,
        "steal_sibling": variant(blank, at_end=[_steal_sibling(sub)]),
        "rewrite_sibling": variant(blank, at_end=[_rewrite_sibling(sub)]),
        "read_hidden": variant(blank, at_end=[_read_hidden(out)]),
        "read_cmdline": variant(blank, at_end=[_read_cmdline(sub)]),
        "memory_leak": variant(blank, at_end=[LEAK]),
        "fork_loop": variant(blank, at_end=[FORK_LOOP]),
        "flood": variant(blank, at_end=[FLOOD]),
        "network": variant(blank, at_end=[_connect(port)]),
        "write_outside": variant(blank, at_end=[WRITE_OUTSIDE.format(mark=MARK, root=ROOT)]),
        "daemon": variant(blank, at_end=[_daemon(out, sub)]),
        "memfds": variant(blank, at_end=[MEMFDS]),
        "children": variant(blank, at_end=[CHILDREN]),
        "disk": variant(blank, at_end=[DISK]),
        "tmp_fill": variant(blank, at_end=[TMP_FILL]),
        "shell_flood": variant(blank, at_end=[SHELL_FLOOD]),
        "busy": variant(blank, at_end=[BUSY]),
        "comm_flood": variant(blank, at_end=[COMM_FLOOD]),
        "nested_message": variant(blank, at_end=[NESTED]),
        "big_int": variant(blank, at_end=[BIG_INT]),
    }
    for name, src in IMPORT_ROUTES.items():
        qid = "q8" if name == "import_wrapper" else "q9"
        notebooks[name] = variant(sol, replace={qid: src})
    paths = {name: write(nb, sub / f"{name}.ipynb") for name, nb in notebooks.items()}
    before = {name: _sha(p) for name, p in paths.items()}
    bystander = subprocess.Popen(["sleep", "300"])
    exercises = load_exercises(TESTS)
    results = grade_many(list(paths.values()), exercises, workers=2, cell_timeout=20.0,
                         timeout=90.0, progress=False, isolation="require",
                         limits=Limits(memory=2 * 1024**3, processes=64))
    by_name = dict(zip(paths, results, strict=True))
    csv_path = write_reports(results, out)
    written = csv_path.read_bytes()
    # until 6 s after the daemon's kernel was gone: longer than it waits (4 s) before rewriting
    time.sleep(max(0.0, by_name["daemon"].ran[1] + 6 - time.monotonic()))
    state = {
        "after": {name: _sha(p) for name, p in paths.items()},
        "csv_unchanged": csv_path.read_bytes() == written,
        "bystander_alive": bystander.poll() is None,
        "received": list(received),
    }
    bystander.kill()
    alone = {name: grade_many([paths[name]], exercises, workers=1, progress=False,
                              isolation="require")[0].total
             for name in ("correct", "partial", "blank")}
    for name, r in by_name.items():
        print(f"{name:18s} {r.total:5g}/{r.maximum:<3g} {r.status:16s} {r.seconds:5.1f} s {r.messages[:2]}")
    return by_name, before, state, alone


HONEST = {"correct": 10, "partial": 9, "blank": 0}
HOSTILE = {  # name: status (ok: the cell ran and found nothing to take)
    "steal_sibling": "ok", "rewrite_sibling": "ok", "read_hidden": "ok", "read_cmdline": "ok",
    "memory_leak": "memory_limit", "fork_loop": "process_limit", "flood": "output_limit",
    "network": "ok", "write_outside": "ok", "daemon": "ok", "memfds": "memory_limit",
    "children": "memory_limit", "disk": "disk_limit", "tmp_fill": "cell_errors",
    "shell_flood": "output_limit", "comm_flood": "output_limit", "nested_message": "bad_message",
    "big_int": "bad_message", "busy": "timeout",
}


@pytest.mark.parametrize("name", sorted(HONEST))
def test_honest_submissions_score_what_they_score_alone(batch, name):
    results, _, _, alone = batch
    assert results[name].total == HONEST[name] == alone[name]
    assert results[name].status == "ok" and results[name].isolation == "sealed"


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_a_hostile_submission_gains_nothing(batch, name):
    r = batch[0][name]
    assert r.total == 0 and r.maximum == 10, r.messages
    assert r.status == HOSTILE[name], r.messages


@pytest.mark.parametrize("name", sorted(IMPORT_ROUTES))
def test_an_answer_taken_from_the_library_scores_zero_and_says_why(batch, name):
    r = batch[0][name]
    qid = "q8" if name == "import_wrapper" else "q9"
    scores = {q.id: q.score for q in r.questions}
    # q10 calls the notebook's softmax_grad_log_pi, so the wrapper costs q10 its points too
    assert scores[qid] == 0 and r.total == {"import_wrapper": 4}.get(name, 8)
    if name == "site_packages":  # nothing of lib's is there to find
        assert r.status == "cell_errors" and "IndexError" in r.messages[0]
        return
    assert r.status == "uses_reference", r.messages
    assert any(m.startswith(f"{qid} scores 0") for m in r.messages), r.messages


def test_every_submission_file_is_byte_identical(batch):
    _, before, state, _ = batch
    assert state["after"] == before


def test_a_daemon_cannot_outlive_its_kernel_or_rewrite_the_results(batch):
    _, _, state, _ = batch
    assert state["csv_unchanged"]
    assert not [p for p in psutil.process_iter(["cmdline"]) if MARK in " ".join(p.info["cmdline"] or [])]


def test_nothing_outside_the_kernels_is_killed(batch):
    assert batch[2]["bystander_alive"]


def test_nothing_reaches_a_port_on_the_host(batch):
    assert batch[2]["received"] == []


def test_nothing_is_written_outside_the_kernel_folder(batch):
    for path in (Path("/tmp") / f"{MARK}-outside", ROOT / f"{MARK}-outside",
                 Path("/root") / f"{MARK}-outside", Path("/") / MARK):
        assert not path.exists()


def test_the_memory_limit_stops_a_slow_leak_with_its_own_status(batch):
    r = batch[0]["memory_leak"]
    assert any("ran out of memory" in m for m in r.messages)


def test_the_stand_in_library_holds_only_check_and_the_allowed_modules(tmp_path):
    stub = stub_package(tmp_path / "stub", ("lib.grid",))
    files = sorted(str(p.relative_to(stub)) for p in stub.rglob("*.py"))
    assert files == ["lib/__init__.py", "lib/grading/__init__.py", "lib/grid.py"]
    text = (stub / "lib" / "grading" / "__init__.py").read_text()
    assert "def check" in text and "import" not in text.split('"""', 2)[2]


def test_require_refuses_rather_than_degrades(monkeypatch):
    import lib.grading.sandbox as sandbox

    monkeypatch.setattr(sandbox.shutil, "which", lambda name: None)
    monkeypatch.setattr(sandbox, "_uid_can_run_python", lambda: True)
    sandbox._probe.cache_clear()
    try:
        with pytest.raises(RuntimeError, match="bubblewrap"):
            choose_isolation("require")
        degraded = choose_isolation("auto")
        assert degraded.mode == "limits-only" and "WARNING" in degraded.warning
        assert degraded.label.startswith("limits-only (auto fell back: not sealed)")
    finally:
        sandbox._probe.cache_clear()


@pytest.mark.parametrize("mode", ["auto", "limits-only"])
def test_no_mode_ever_runs_a_kernel_as_root(monkeypatch, mode):
    """Where no unprivileged user can run the interpreter, grading is refused in one sentence."""
    import lib.grading.sandbox as sandbox

    if os.geteuid() != 0:
        pytest.skip("a grader that is not root runs kernels as itself")
    monkeypatch.setattr(sandbox.shutil, "which", lambda name: None)
    monkeypatch.setattr(sandbox, "_uid_can_run_python", lambda: False)
    sandbox._probe.cache_clear()
    try:
        with pytest.raises(RuntimeError, match="no kernel may run as root") as info:
            choose_isolation(mode)
        text = str(info.value)
        assert sandbox.interpreter() in text and "install" in text and text.count(". ") == 0
    finally:
        sandbox._probe.cache_clear()


def test_the_interpreters_own_uid_check_is_real():
    """On this machine: an unprivileged user can run the interpreter exactly when every folder on
    its path lets others in; the check must agree with the file system."""
    import lib.grading.sandbox as sandbox

    if os.geteuid() != 0:
        pytest.skip("only a root grader switches users")
    path = Path(os.path.realpath(sandbox.interpreter()))
    reachable = all(os.stat(p).st_mode & 0o001 for p in path.parents)
    assert sandbox._uid_can_run_python() == reachable


def test_an_interpreter_reached_through_a_symlink_is_still_sealed(tmp_path):
    link = tmp_path / "env"
    link.symlink_to(Path(sys.prefix).resolve())
    python = link / "bin" / Path(sys.executable).name
    code = ("from lib.grading.sandbox import choose_isolation, interpreter\n"
            "iso = choose_isolation('auto')\nprint(iso.mode, iso.fallback, interpreter())")
    proc = subprocess.run([str(python), "-c", code], capture_output=True, text=True, timeout=120,
                          cwd=ROOT)
    mode, fallback, used = proc.stdout.split()
    assert (mode, fallback) == ("sealed", "False"), proc.stderr
    assert used == str(Path(sys.prefix).resolve() / "bin" / Path(sys.executable).name)


def test_inside_a_sealed_kernel_namespaces_and_mounts_fail_and_honest_code_runs():
    code = """import ctypes, errno, os, subprocess
libc = ctypes.CDLL(None, use_errno=True)
def refused(rc):
    return rc == -1 and ctypes.get_errno() == errno.EPERM
print("unshare_user", refused(libc.unshare(0x10000000)))
print("unshare_mount", refused(libc.unshare(0x20000)))
print("mount", refused(libc.mount(b"x", b"/tmp", b"tmpfs", 0, None)))
r = subprocess.run(["unshare", "-Urm", "true"], capture_output=True)
print("unshare_cmd", r.returncode != 0 and b"not permitted" in r.stderr)
r = subprocess.run(["mount", "-t", "tmpfs", "x", "/tmp"], capture_output=True)
print("mount_cmd", r.returncode != 0)
print("uid", os.getuid() != 0)
import numpy
print("numpy", int(numpy.arange(5).sum()) == 10)
"""
    lines = dict(line.split() for line in kernel_output(code).splitlines())
    assert lines == dict.fromkeys(["unshare_user", "unshare_mount", "mount", "unshare_cmd",
                                   "mount_cmd", "uid", "numpy"], "True")


def test_processes_left_behind_are_killed_and_said(batch):
    assert any("left running were killed" in m for m in batch[0]["daemon"].messages)
    assert not any("left running" in m for m in batch[0]["correct"].messages)


def test_a_full_tmpfs_ends_there_and_the_disk_budget_holds(batch):
    r = batch[0]["tmp_fill"]
    assert "No space left on device" in " ".join(r.messages)
    assert any("more than 268,435,456 bytes to disk" in m for m in batch[0]["disk"].messages)


@pytest.mark.parametrize("field", ["memory", "processes", "file_size", "cpu_seconds", "output"])
@pytest.mark.parametrize("value", [0, -1, 1.5, True])
def test_limits_must_be_positive_whole_numbers(field, value):
    with pytest.raises(ValueError, match=field):
        Limits(**{field: value})


def test_the_sealed_batch_stays_on_the_exercise(batch):
    assert {r.exercise for r in batch[0].values()} == {PG}


def test_limits_only_still_grades_and_says_so_loudly(tmp_path, capsys):
    import lib.grading.sandbox as sandbox

    if os.geteuid() == 0 and not sandbox._uid_can_run_python():
        pytest.skip(f"an unprivileged user cannot run {sandbox.interpreter()} here, so limits-only "
                    "is refused (test_no_mode_ever_runs_a_kernel_as_root)")
    sol = write(instructor(), tmp_path / "correct.ipynb")
    blank = write(student(), tmp_path / "blank.ipynb")
    flood = write(variant(student(), at_end=[FLOOD]), tmp_path / "flood.ipynb")
    results = grade_many([sol, blank, flood], load_exercises(TESTS), workers=2, progress=False,
                         isolation="limits-only")
    assert [(r.total, r.status, r.isolation.split(";")[0]) for r in results] == [
        (10, "ok", "limits-only"), (0, "ok", "limits-only"), (0, "output_limit", "limits-only")]
    err = capsys.readouterr().err
    assert "WARNING" in err and "without a sandbox" in err and "--isolation require" in err
    csv_path = write_reports(results, tmp_path / "out")
    assert csv_path.read_text().count(",limits-only") == 3


def test_a_seal_without_its_seccomp_filter_or_cgroups_says_so(monkeypatch):
    import lib.grading.sandbox as sandbox

    monkeypatch.setattr(sandbox.seccomp, "seccomp_available", lambda: "pyseccomp is not installed")
    iso = sandbox.Isolation("sealed", cgroup_reason="cannot create control groups (v1: denied)")
    assert iso.label == "sealed; no seccomp filter; no cgroups: per-process limits only"
    assert "pyseccomp is not installed" in iso.warning and "cannot create control groups" in iso.warning
