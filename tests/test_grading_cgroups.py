"""One control group per submission: memory with memfds counted, processes, kill, clean-up."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lib.grading import cgroups

LAYOUT, WHY = cgroups.cgroup_support()
pytestmark = pytest.mark.skipif(LAYOUT is None, reason=f"no control groups here: {WHY}")


def _run_in(group: cgroups.SubmissionCgroup, code: str) -> subprocess.CompletedProcess:
    join = f"import os\nfor p in {group.procs_files!r}:\n    open(p, 'w').write(str(os.getpid()))\n"
    return subprocess.run([sys.executable, "-c", join + code], capture_output=True, text=True,
                          timeout=120)


@pytest.fixture
def group():
    g = cgroups.SubmissionCgroup(LAYOUT, memory=256 * 1024**2, processes=32)
    yield g
    g.kill()
    g.remove()


def test_a_graders_kernels_weigh_as_many_processes_as_it_runs_kernels(group):
    if LAYOUT.version == 2:
        parent, name, unit = LAYOUT.parents[0], "cpu.weight", 100
        if not (parent / name).exists():
            pytest.skip("the cpu controller is not enabled for the grader's groups here")
    else:
        parent, name, unit = LAYOUT.parents[cgroups.V1_CONTROLLERS.index("cpu")], "cpu.shares", cgroups.CPU_SHARE
    assert cgroups.KERNELS_WEIGHED == (os.cpu_count() or 1) + 1
    assert int((parent / name).read_text()) == unit * cgroups.KERNELS_WEIGHED
    assert int((group.dirs[-1] / name).read_text()) == unit


MEMFDS = """
fds = []
for i in range(12):  # 768 MiB in memfds, which belong to no process's address space
    fd = os.memfd_create("x")
    os.pwrite(fd, b"x" * (64 * 1024**2), 0)
    fds.append(fd)
print("held", len(fds))
"""


def test_memfd_pages_count_toward_the_submission_and_the_breach_is_seen(group):
    assert group.breaches() == {"memory": 0, "processes": 0}
    proc = _run_in(group, MEMFDS)
    assert proc.returncode == -9 and "held" not in proc.stdout
    assert group.breaches()["memory"] >= 1


def test_children_share_the_memory_limit(group):
    code = """
import time
for i in range(4):  # four children of 100 MiB each: 400 MiB of a 256 MiB group
    if os.fork() == 0:
        os.close(1), os.close(2)
        b = bytearray(100 * 1024**2)
        for j in range(0, len(b), 4096):
            b[j] = 1
        time.sleep(30)
        os._exit(0)
time.sleep(3)
"""
    _run_in(group, code)
    assert group.breaches()["memory"] >= 1


def test_the_process_limit_holds_for_the_whole_group(group):
    code = """
import time
n = 0
try:
    for i in range(100):
        if os.fork() == 0:
            os.close(1), os.close(2)
            time.sleep(30)
            os._exit(0)
        n += 1
except OSError as exc:
    print("stopped", n, exc.errno)
"""
    proc = _run_in(group, code)
    stopped, n, errno = proc.stdout.split()
    assert stopped == "stopped" and int(n) < 32 and int(errno) == 11  # EAGAIN
    assert group.breaches()["processes"] >= 1
    assert group.kill() >= int(n)
    assert group.pids() == set()


def test_kill_empties_the_group_of_a_double_forked_daemon(group):
    subprocess.Popen(["sh", "-c", f"echo $$ > {group.procs_files[0]}; "
                      + "; ".join(f"echo $$ > {p}" for p in group.procs_files[1:])
                      + "; (setsid sh -c 'sleep 300 & sleep 300' &); sleep 300"])
    for _ in range(500):  # the three sleeps: the transient subshell that forks the daemon is gone by then
        if len(_sleeping(group)) >= 3:
            break
        time.sleep(0.01)
    assert len(_sleeping(group)) >= 3
    assert group.kill() >= 3 and group.pids() == set()


def _sleeping(group) -> set[int]:
    """The processes of ``group`` that run ``sleep``."""
    found = set()
    for pid in group.pids():
        try:
            if Path(f"/proc/{pid}/comm").read_text().strip() == "sleep":
                found.add(pid)
        except OSError:
            pass
    return found


def test_a_crashed_graders_groups_are_removed(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    stale = [p.parent / f"socrl-{dead}" for p in LAYOUT.parents]
    for folder in stale:  # with a group nested in its kernel's group, as a grader inside one makes
        (folder / "kernel-0" / "socrl-1" / "kernel-1").mkdir(parents=True)
    for parent in LAYOUT.parents:
        cgroups._remove_stale(parent.parent)
    assert not any(folder.exists() for folder in stale)
    assert all(p.exists() for p in LAYOUT.parents)  # this grader's own stay
